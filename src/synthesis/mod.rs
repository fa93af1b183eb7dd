//! Stage 5, synthesis: specifications rounded onto cells ([`spec`], the one place rounding is
//! decided), the worklist fixed points and the plan search ([`games`]), and controllers with
//! modes ([`controller`]). Sees only cell and input ids and the transition store.

pub mod spec;
pub mod games;
pub mod controller;
