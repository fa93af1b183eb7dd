//! `symbench`: a simulation-in-the-loop testbench for symbolic controllers built on feedback
//! refinement relations, implementing Ren & Dimarogonas, "Symbolic abstractions for nonlinear
//! control systems via feedback refinement relation" (Automatica 2020), with the sound choices of
//! `THEORY.md` as defaults and the paper's literal formulas as labelled variants.
//!
//! Modules are listed in dependency order: each uses only those above it.

pub mod error;
pub mod math;
pub mod quantize;
pub mod grid;
pub mod model;
pub mod abstraction;
pub mod check;
pub mod spec;
pub mod synth;
pub mod controller;
pub mod plant;
pub mod arm;
pub mod mismatch;
pub mod sim;
pub mod output;
pub mod record;
pub mod world;

pub use error::{Error, Result};
