//! Parameters of the time-delay model: the delays of eq. (21) counted in sampling periods, the
//! transition rule (sound, or eq. (17) as printed), the level lattice and the memory budget.

use crate::error::{Error, Result};
use crate::model::delays::Delays;

/// Two times whose difference is below this are equal when delays are counted in periods.
pub const PERIOD_TOLERANCE_SECS: f64 = 1e-9;

/// The largest number of history segments or pending inputs a model may carry: each multiplies
/// the state count, so beyond this no world fits in memory anyway.
pub const MAX_DELAY_PERIODS: usize = 8;

/// How one sampling period of the time-delay system is over-approximated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelayRule {
    /// THEORY.md 9 with the reach tube of 9.10 (b): the delayed term over the period is a
    /// bounded disturbance whose interval is the oldest history segment's level; the applied
    /// input is the oldest pending one; the new segment's level is the tube's range. Sound.
    Sound,
    /// Eq. (17) as printed: radius `2 theta2 e^{L2 tau}` around the DDE solution from the spline
    /// of the knots' q, with `theta2` the largest zoom step of the knot cells (0 for unrefined
    /// cells) and the chosen input applied at once (the input delay ignored). UNSOUND
    /// (THEORY.md 7.11); for comparison only.
    PaperLiteral {
        /// The paper's `L2`, a Lipschitz constant of f with respect to the sup norm of `x_t`, 1/s.
        lipschitz: f64,
    },
}

impl DelayRule {
    /// The name used in world files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            DelayRule::Sound => "sound",
            DelayRule::PaperLiteral { .. } => "paper",
        }
    }

    /// Whether the rule is sound by construction.
    pub fn is_sound(&self) -> bool {
        matches!(self, DelayRule::Sound)
    }
}

/// How a state bounds the delayed component on its history segments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentRanges {
    /// Every state keeps a level per segment: the rounded range of `x_j` over the reach tube of
    /// the period that made it (THEORY.md 9.10 (b)). The tightest; states multiply by the
    /// levels that reach each cell.
    PerState,
    /// The newest segment's range is a function of the newest cell: the least hull `W(c)` of the
    /// tubes of every period that can end in `c` (a fixed point over all cells and inputs). One
    /// level per cell, so the states are `(cell, pending inputs)`: as many as with an input delay
    /// alone. Needs Theta = tau.
    PerCell,
    /// One range for every cell: the least containing the domain's range of `x_j` and every
    /// tube under it. The robust baseline (the delayed term as a disturbance bounded over all
    /// of X), with the same states as per cell. Needs Theta = tau.
    Global,
}

impl SegmentRanges {
    /// The name used in world files and reports.
    pub fn name(self) -> &'static str {
        match self {
            SegmentRanges::PerState => "per-state",
            SegmentRanges::PerCell => "per-cell",
            SegmentRanges::Global => "global",
        }
    }
}

/// The delays of eq. (21) in sampling periods: `Theta = n_segments tau`, `r = n_pending tau`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelaySteps {
    /// Theta / tau: history segments between the knots `x(t - Theta + j tau)`; `K = n_segments + 1`
    /// knots. 0 makes the delayed term `alpha x_j(t)` part of the instantaneous dynamics.
    pub n_segments: usize,
    /// r / tau: inputs sent but not yet applied, oldest first.
    pub n_pending: usize,
    /// alpha, 1/s.
    pub gain: f64,
    /// The delayed component j (read and written: `x_j' += alpha x_j(t - Theta)`), the last one.
    pub component: usize,
}

/// `value / tau` as a whole number of periods, or an error naming `key`.
fn periods(key: &str, value_secs: f64, tau_secs: f64) -> Result<usize> {
    let ratio = value_secs / tau_secs;
    let whole = ratio.round();
    if !(value_secs >= 0.0 && value_secs.is_finite())
        || (value_secs - whole * tau_secs).abs() > PERIOD_TOLERANCE_SECS
    {
        return Err(Error::invalid(
            key,
            format!(
                "the time-delay model needs a whole number of sampling periods (abstraction.tau_secs = {tau_secs} s, within {PERIOD_TOLERANCE_SECS:e} s), got {value_secs} s; use a multiple of tau or abstraction.delay_model = \"none\""
            ),
        ));
    }
    if whole as usize > MAX_DELAY_PERIODS {
        return Err(Error::invalid(
            key,
            format!(
                "{value_secs} s is {whole} periods; the time-delay model carries at most {MAX_DELAY_PERIODS} (each multiplies the state count)"
            ),
        ));
    }
    Ok(whole as usize)
}

impl DelaySteps {
    /// Counts the delays in periods of `tau_secs` for a system with `state_dim` components.
    /// Errors name the world key (`delays.state_delay_secs`, `delays.input_delay_secs`).
    pub fn new(delays: &Delays, tau_secs: f64, state_dim: usize) -> Result<Self> {
        if !delays.delayed_gain.is_finite() {
            return Err(Error::invalid("delays.delayed_gain", "must be finite"));
        }
        Ok(DelaySteps {
            n_segments: periods("delays.state_delay_secs", delays.state_delay_secs, tau_secs)?,
            n_pending: periods("delays.input_delay_secs", delays.input_delay_secs, tau_secs)?,
            gain: delays.delayed_gain,
            component: state_dim.saturating_sub(1),
        })
    }

    /// The number of knots K = Theta/tau + 1.
    pub fn n_knots(&self) -> usize {
        self.n_segments + 1
    }
}

/// Parameters of the time-delay model (the delay-free [`AbstractionParams`] give tau, the
/// growth bound's disturbance, the substeps, the margin and the overflow semantics).
///
/// [`AbstractionParams`]: crate::abstraction::AbstractionParams
#[derive(Debug, Clone, PartialEq)]
pub struct TimeDelayParams {
    /// The transition rule.
    pub rule: DelayRule,
    /// The delays in periods.
    pub steps: DelaySteps,
    /// How states bound the history segments.
    pub segments: SegmentRanges,
    /// The step Δ of the level lattice, in units of the delayed component.
    pub level_step: f64,
    /// The model is refused when its estimated memory exceeds this, bytes (worlds set the
    /// program's budget, [`crate::budget::bytes`]).
    pub max_bytes: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delays(theta: f64, r: f64) -> Delays {
        Delays { state_delay_secs: theta, input_delay_secs: r, delayed_gain: 0.2, ..Delays::none(1) }
    }

    #[test]
    fn delays_count_in_whole_periods() {
        let s = DelaySteps::new(&delays(0.4, 0.2), 0.2, 2).expect("multiples");
        assert_eq!((s.n_segments, s.n_pending, s.component, s.n_knots()), (2, 1, 1, 3));
        let zero = DelaySteps::new(&delays(0.0, 0.0), 0.2, 2).expect("zero");
        assert_eq!((zero.n_segments, zero.n_pending), (0, 0));
        // 3 · 0.2 = 0.6000000000000001 is still three periods.
        assert_eq!(DelaySteps::new(&delays(0.6000000000000001, 0.0), 0.2, 2).expect("ok").n_segments, 3);
    }

    #[test]
    fn fractions_of_a_period_name_their_key() {
        let key = |d: Delays| match DelaySteps::new(&d, 0.2, 2) {
            Err(Error::InvalidParameter { what, .. }) => what,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(key(delays(0.3, 0.0)), "delays.state_delay_secs");
        assert_eq!(key(delays(0.2, 0.05)), "delays.input_delay_secs");
        assert_eq!(key(delays(-0.2, 0.0)), "delays.state_delay_secs");
        assert_eq!(key(delays(2.0, 0.0)), "delays.state_delay_secs");
    }
}
