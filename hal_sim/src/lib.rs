//! Simulated LRU hardware behind the etna/hal contract.
