//! Stage 5, synthesis: specifications rounded onto cells ([`spec`], the one place rounding is
//! decided), the worklist fixed points and the plan search ([`games`]), and controllers with
//! modes ([`controller`]), and the same games on the implicit time-delay model
//! ([`shift_games`]) and the predictor for long input delays ([`predictor`]). Sees only cell
//! and input ids and the transition relation.

pub mod spec;
pub mod games;
pub mod controller;
pub mod shift_games;
pub mod predictor;
