//! Validated integration (`abstraction.integration = "validated"`, the default): a proven bound
//! on the error of the build's own RK4, so that a reach box `RK4(s) ± (growth bound + E)` holds
//! every exact successor without an estimated margin.
//!
//! `scalar.rs` is the arithmetic a vector field is written in; `series.rs` evaluates it as
//! Taylor series with interval coefficients (the flow's and RK4's fifth-order terms),
//! `rounded.rs` as a running error analysis of its `f64` evaluation, `apriori.rs` encloses the
//! solutions over a step, and `bound.rs` puts them together into the bound of one period
//! (its doc has the argument). The bound is one vector per input, computed once over the whole
//! start region, so a validated build costs the same per cell as an RK4 build.

mod apriori;
mod bound;
mod rounded;
mod scalar;
mod series;
#[cfg(test)]
mod tests;

pub use apriori::apriori_box;
pub use bound::{BoundFailure, Field, Rk4ErrorBound, rk4_error_bound};
pub use rounded::Rounded;
pub use scalar::{Scalar, mag};
pub use series::{ORDER, Series};
