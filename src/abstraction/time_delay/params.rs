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

/// The delays of eq. (21) in sampling periods: `Theta = (n_segments + state_fraction) tau` and
/// `r = (n_pending - 1 + input_fraction) tau` when the input delay is not a whole number of
/// periods, `r = n_pending tau` when it is (THEORY.md 9.11 (c)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelaySteps {
    /// The whole periods of Theta, `N`: history segments between the knots
    /// `x(t - Theta + j tau)`; `K = N + 1` knots. 0 (with no fraction) makes the delayed term
    /// `alpha x_j(t)` part of the instantaneous dynamics.
    pub n_segments: usize,
    /// Inputs sent and not yet applied in full, oldest first: `r / tau`, or its whole part plus
    /// one when the applied input switches inside the period.
    pub n_pending: usize,
    /// alpha, 1/s.
    pub gain: f64,
    /// The delayed component j (read and written: `x_j' += alpha x_j(t - Theta)`):
    /// `delays.delayed_state`, else the last one.
    pub component: usize,
    /// The part of `r` past whole periods, as a fraction `f` of the period: the plant applies
    /// the oldest pending input on `[0, f tau)` and the next one on `[f tau, tau)`. 0 for a whole
    /// number of periods.
    pub input_fraction: f64,
    /// The part of `Theta` past whole periods, as a fraction `g` of the period: the delayed term
    /// reads one history segment on `[0, g tau)` and the next on `[g tau, tau)`. 0 for whole
    /// periods; only with `n_segments >= 1`.
    pub state_fraction: f64,
}

/// `value / tau` as whole periods and the fraction of a period past them (0 within
/// [`PERIOD_TOLERANCE_SECS`] of a whole number), or an error naming `key`.
fn periods(key: &str, value_secs: f64, tau_secs: f64) -> Result<(usize, f64)> {
    if !(value_secs >= 0.0 && value_secs.is_finite()) {
        return Err(Error::invalid(
            key,
            format!("must be a finite delay of 0 s or more, got {value_secs} s"),
        ));
    }
    let ratio = value_secs / tau_secs;
    let whole = ratio.round();
    let (whole, fraction) = if (value_secs - whole * tau_secs).abs() <= PERIOD_TOLERANCE_SECS {
        (whole, 0.0)
    } else {
        (ratio.floor(), ratio - ratio.floor())
    };
    if whole as usize > MAX_DELAY_PERIODS {
        return Err(Error::invalid(
            key,
            format!(
                "{value_secs} s is {whole} periods (abstraction.tau_secs = {tau_secs} s); the time-delay model carries at most {MAX_DELAY_PERIODS} (each multiplies the state count)"
            ),
        ));
    }
    Ok((whole as usize, fraction))
}

impl DelaySteps {
    /// Counts the delays in periods of `tau_secs` for a system with `state_dim` components.
    /// Errors name the world key (`delays.state_delay_secs`, `delays.input_delay_secs`).
    pub fn new(delays: &Delays, tau_secs: f64, state_dim: usize) -> Result<Self> {
        if !delays.delayed_gain.is_finite() {
            return Err(Error::invalid("delays.delayed_gain", "must be finite"));
        }
        let (n_segments, state_fraction) =
            periods("delays.state_delay_secs", delays.state_delay_secs, tau_secs)?;
        if n_segments == 0 && state_fraction > 0.0 {
            return Err(Error::invalid(
                "delays.state_delay_secs",
                format!(
                    "{} s is less than one sampling period (abstraction.tau_secs = {tau_secs} s): the time-delay model takes Theta = 0 or Theta >= tau (a shorter delay reads the period being computed)",
                    delays.state_delay_secs
                ),
            ));
        }
        let (whole_pending, input_fraction) =
            periods("delays.input_delay_secs", delays.input_delay_secs, tau_secs)?;
        Ok(DelaySteps {
            n_segments,
            n_pending: whole_pending + usize::from(input_fraction > 0.0),
            gain: delays.delayed_gain,
            component: delays.component(state_dim),
            input_fraction,
            state_fraction,
        })
    }

    /// The number of knots K = Theta/tau + 1 (whole periods).
    pub fn n_knots(&self) -> usize {
        self.n_segments + 1
    }

    /// Inputs the plant applies over one period: 2 when the input delay is not a whole number
    /// of periods, else 1.
    pub fn window(&self) -> usize {
        1 + usize::from(self.input_fraction > 0.0)
    }

    /// Whether a delay is not a whole number of periods.
    pub fn is_fractional(&self) -> bool {
        self.input_fraction > 0.0 || self.state_fraction > 0.0
    }

    /// The per-cell lags a period reads, oldest first (THEORY.md 9.11 (c)): with
    /// `Theta = (N + g) tau` the delayed term over `[0, g tau)` reads the period that ended `N`
    /// periods ago (lag `N`), and over `[g tau, tau)` the one that ended `N - 1` periods ago; with
    /// `g = 0` only the latter. Empty for Theta = 0.
    pub fn lags_read(&self) -> Vec<usize> {
        match (self.n_segments, self.state_fraction > 0.0) {
            (0, _) => Vec::new(),
            (n, true) => vec![n, n - 1],
            (n, false) => vec![n - 1],
        }
    }

    /// The pieces of one period, as (start fraction, end fraction, index of the applied input in
    /// the window, index of the lag read in [`DelaySteps::lags_read`]), split where the applied
    /// input or the history segment read changes.
    pub fn pieces(&self) -> Vec<(f64, f64, usize, usize)> {
        let mut cuts = vec![0.0, 1.0];
        for f in [self.input_fraction, self.state_fraction] {
            if f > 0.0 && f < 1.0 {
                cuts.push(f);
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let has_split_lag = self.state_fraction > 0.0 && self.n_segments > 0;
        cuts.windows(2)
            .map(|w| {
                let input = usize::from(self.input_fraction > 0.0 && w[0] >= self.input_fraction);
                let lag = usize::from(has_split_lag && w[0] >= self.state_fraction);
                (w[0], w[1], input, lag)
            })
            .collect()
    }
}

/// How a controller for the input delay is synthesized (`abstraction.delay_controller`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelayController {
    /// On the product of cells and pending inputs (exact: every state's own controller).
    Exact,
    /// Predicting the first periods of the input delay and solving the rest exactly on the
    /// product with `exact_periods` pending inputs (0: the delay-free relation of (cell, applied
    /// input), THEORY.md 9.11 (b)): its size does not grow as `|U|^d`, and it is a guarantee only
    /// where certified from the initial state (`crate::synthesis::predictor`).
    Predictor {
        /// Periods of input delay solved exactly (fewer than the delay's).
        exact_periods: usize,
    },
}

impl DelayController {
    /// The name used in world files and reports.
    pub fn name(self) -> &'static str {
        match self {
            DelayController::Exact => "exact",
            DelayController::Predictor { .. } => "predictor",
        }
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
    /// How the controller treats the input delay.
    pub controller: DelayController,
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
        assert_eq!((s.window(), s.is_fractional(), s.lags_read()), (1, false, vec![1]));
        let zero = DelaySteps::new(&delays(0.0, 0.0), 0.2, 2).expect("zero");
        assert_eq!((zero.n_segments, zero.n_pending), (0, 0));
        // 3 · 0.2 = 0.6000000000000001 is still three periods.
        assert_eq!(DelaySteps::new(&delays(0.6000000000000001, 0.0), 0.2, 2).expect("ok").n_segments, 3);
    }

    /// r = 0.3 s and Theta = 0.3 s with tau = 0.2 s: two pending inputs applied in a window of
    /// two, switching at half the period, where the delayed term also moves to the newer segment.
    #[test]
    fn fractions_of_a_period_split_the_period() {
        let s = DelaySteps::new(&delays(0.3, 0.3), 0.2, 2).expect("fractional");
        assert_eq!((s.n_segments, s.n_pending, s.window(), s.is_fractional()), (1, 2, 2, true));
        assert!((s.input_fraction - 0.5).abs() < 1e-12 && (s.state_fraction - 0.5).abs() < 1e-12);
        assert_eq!(s.lags_read(), vec![1, 0]);
        let pieces = s.pieces();
        assert_eq!(pieces.len(), 2);
        assert_eq!((pieces[0].2, pieces[0].3, pieces[1].2, pieces[1].3), (0, 0, 1, 1));
        // r = 0.05 s: the chosen input itself applies from a quarter of the period on.
        let r = DelaySteps::new(&delays(0.2, 0.05), 0.2, 2).expect("fractional input");
        assert_eq!((r.n_pending, r.window(), r.lags_read()), (1, 2, vec![0]));
        let cuts: Vec<(f64, usize)> = r.pieces().iter().map(|p| (p.1, p.2)).collect();
        assert_eq!(cuts.len(), 2);
        assert!((cuts[0].0 - 0.25).abs() < 1e-12 && cuts[0].1 == 0 && cuts[1].1 == 1);
        // Theta = 0.5 tau would read the period being computed.
        assert!(DelaySteps::new(&delays(0.1, 0.0), 0.2, 2).is_err());
        // r = 2.5 tau and Theta = 1.25 tau: three pieces.
        let three = DelaySteps::new(&delays(0.25, 0.5), 0.2, 2).expect("fractional");
        assert_eq!((three.n_pending, three.pieces().len()), (3, 3));
    }

    #[test]
    fn bad_delays_name_their_key() {
        let key = |d: Delays| match DelaySteps::new(&d, 0.2, 2) {
            Err(Error::InvalidParameter { what, .. }) => what,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(key(delays(0.1, 0.0)), "delays.state_delay_secs");
        assert_eq!(key(delays(0.2, -0.05)), "delays.input_delay_secs");
        assert_eq!(key(delays(-0.2, 0.0)), "delays.state_delay_secs");
        assert_eq!(key(delays(2.0, 0.0)), "delays.state_delay_secs");
        assert_eq!(key(delays(0.2, f64::INFINITY)), "delays.input_delay_secs");
    }
}
