//! Pure controllers: steering and wheel velocity interface, Kanayama NLC (4.2.1), arm joint PD, trajectories.
