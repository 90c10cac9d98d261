//! Cyclic executor, clocks, real-time setup, shutdown, timing statistics and the iceoryx2 shell of every etna process.
