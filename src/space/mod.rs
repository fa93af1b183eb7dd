//! Stage 1, the state space: one-axis quantizers (uniform, logarithmic eq. (2)/(20), zoom eq. (4)-(7))
//! and the partition of X they generate, with zoom refinement of grid cells (eq. (13)). Uses
//! `math`; knows nothing about dynamics.

pub mod quantize;
pub mod grid;
