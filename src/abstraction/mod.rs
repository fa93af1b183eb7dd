//! Stage 3, the symbolic model: from the partition, the input alphabet and the dynamics to a
//! transition relation. The delay-free model `T_{tau,eta}(Σ)` of Section 4 (eq. (10), made sound
//! as THEORY.md 7.5-7.8 prescribe) is built from [`Overapproximation`] into the compressed
//! [`Abstraction`] store and can be exported as JSON. Uses `math`, `space` and `model`; knows
//! nothing about specifications, controllers or plants.

pub mod inputs;
pub mod params;
pub mod overapprox;
pub mod invariance;
pub mod post;
pub mod pre_lists;
pub mod pre_index;
pub mod store;
pub mod system;
pub mod export;
pub mod shift_register;
pub mod time_delay;

pub use export::export_json;
pub use inputs::{InputId, InputSet};
pub use overapprox::{Overapproximation, Successors};
pub use params::{AbstractionParams, GrowthBound, Integration, NominalStart, Overflow};
pub use post::Post;
pub use store::{Abstraction, AbstractionStats, MAX_PAIRS, NominalSuccessors, check_pairs};
pub use system::TransitionSystem;
