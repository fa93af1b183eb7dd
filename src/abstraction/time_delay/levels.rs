//! Levels: intervals of the delayed component on a lattice of step Δ (`abstraction.delay_level_step`),
//! `[k_lo Δ, k_hi Δ]` with integers `k_lo <= k_hi`. A history segment's range is rounded outward
//! onto a level, so that the time-delay model keeps a few symbols per segment instead of a
//! continuum (THEORY.md 9.10, "round the interval outward onto a few levels").

use crate::error::{Error, Result};

/// One level: the lattice interval `[lo_steps · Δ, hi_steps · Δ]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Level {
    /// Lower end in lattice steps.
    pub lo_steps: i32,
    /// Upper end in lattice steps (`>= lo_steps`).
    pub hi_steps: i32,
}

/// The level lattice of step Δ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelLattice {
    step: f64,
}

/// The largest |k| of a lattice point: values beyond `2^30 Δ` are refused rather than wrapped.
const MAX_STEPS: f64 = (1u64 << 30) as f64;

impl LevelLattice {
    /// A lattice of step `step > 0` (units of the delayed component).
    pub fn new(step: f64) -> Result<Self> {
        if !(step > 0.0 && step.is_finite()) {
            return Err(Error::invalid(
                "delay_level_step",
                format!("must be positive and finite, got {step}"),
            ));
        }
        Ok(LevelLattice { step })
    }

    /// The step Δ.
    pub fn step(&self) -> f64 {
        self.step
    }

    /// The smallest level containing `[lo, hi]` (rounded outward, so that the level's closed
    /// interval contains the given one even after floating-point rounding).
    pub fn round_outward(&self, lo: f64, hi: f64) -> Result<Level> {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi)
            || (lo / self.step).abs() > MAX_STEPS
            || (hi / self.step).abs() > MAX_STEPS
        {
            return Err(Error::invalid(
                "delay_level_step",
                format!("the interval [{lo}, {hi}] has no level on a lattice of step {}", self.step),
            ));
        }
        let mut lo_steps = (lo / self.step).floor() as i32;
        while f64::from(lo_steps) * self.step > lo {
            lo_steps -= 1;
        }
        let mut hi_steps = (hi / self.step).ceil() as i32;
        while f64::from(hi_steps) * self.step < hi {
            hi_steps += 1;
        }
        Ok(Level { lo_steps, hi_steps })
    }

    /// The level's interval `(lo, hi)`.
    pub fn interval(&self, level: Level) -> (f64, f64) {
        (f64::from(level.lo_steps) * self.step, f64::from(level.hi_steps) * self.step)
    }
}

/// Interned levels: a dense id per distinct level, in order of first use.
#[derive(Debug, Clone, Default)]
pub struct LevelTable {
    levels: Vec<Level>,
    ids: std::collections::HashMap<Level, u32>,
}

impl LevelTable {
    /// The id of a level, interning it if new.
    pub fn intern(&mut self, level: Level) -> u32 {
        if let Some(id) = self.ids.get(&level) {
            return *id;
        }
        let id = self.levels.len() as u32;
        self.levels.push(level);
        self.ids.insert(level, id);
        id
    }

    /// The id of a level already interned.
    pub fn id(&self, level: Level) -> Option<u32> {
        self.ids.get(&level).copied()
    }

    /// The level of an id.
    pub fn level(&self, id: u32) -> Level {
        self.levels[id as usize]
    }

    /// Number of distinct levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Whether no level was interned.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_is_outward_and_exact_on_lattice_points() {
        let lattice = LevelLattice::new(0.1).expect("valid");
        let level = lattice.round_outward(0.25, 0.31).expect("level");
        assert_eq!(level, Level { lo_steps: 2, hi_steps: 4 });
        let (lo, hi) = lattice.interval(level);
        assert!(lo <= 0.25 && hi >= 0.31);
        // 0.3 / 0.1 = 2.9999999999999996: both ends still contain 0.3.
        let (lo, hi) = lattice.interval(lattice.round_outward(0.3, 0.3).expect("level"));
        assert!(lo <= 0.3 && hi >= 0.3, "{lo} {hi}");
        let negative = lattice.round_outward(-0.35, -0.05).expect("level");
        assert_eq!(negative, Level { lo_steps: -4, hi_steps: 0 });
        assert!(lattice.round_outward(f64::NAN, 0.0).is_err());
        assert!(lattice.round_outward(1.0, 0.0).is_err());
        assert!(LevelLattice::new(0.0).is_err());
    }

    #[test]
    fn interning_gives_dense_ids() {
        let mut table = LevelTable::default();
        let a = Level { lo_steps: 0, hi_steps: 1 };
        let b = Level { lo_steps: -1, hi_steps: 1 };
        assert_eq!(table.intern(a), 0);
        assert_eq!(table.intern(b), 1);
        assert_eq!(table.intern(a), 0);
        assert_eq!(table.len(), 2);
        assert_eq!(table.level(1), b);
        assert_eq!(table.id(b), Some(1));
    }
}
