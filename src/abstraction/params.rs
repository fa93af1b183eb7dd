//! The parameters of the delay-free abstraction: where the nominal trajectory starts, the growth
//! bound (sound and paper-literal variants, THEORY.md 7.5-7.7) and the overflow semantics (7.8).

/// Where the nominal trajectory of a cell starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NominalStart {
    /// At the quantized measurement `q`, as in eq. (10).
    Q,
    /// At the cell centre, as in SCOTS (smaller deviation for log cells).
    Centre,
}

/// How the deviation at time 0 grows over one sampling period.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum GrowthBound {
    /// Reissig's growth bound `e^{L_M tau} r0 + ∫ e^{L_M s} w ds` with the system's Metzler
    /// matrix (THEORY.md 7.6 (b)). Sound, componentwise; the default.
    Metzler,
    /// `e^{L tau} max_i r0_i` in every component, with an infinity-norm Lipschitz constant `L`
    /// (THEORY.md 7.6 (a)). Sound if `L` is one.
    Scalar {
        /// Infinity-norm Lipschitz constant of `f` in `x`.
        lipschitz: f64,
    },
    /// Eq. (10) exactly as printed: `theta1 e^{L1 tau} (|q_i| + [q_i = 0])` per component.
    /// UNSOUND in the dead zone and under coupling (THEORY.md 7.5, 7.6); for comparison only.
    PaperLiteral {
        /// The paper's `L1`.
        lipschitz: f64,
        /// `theta1 = eta/(1 - eta)` of each state axis's logarithmic quantizer.
        theta1: Vec<f64>,
    },
}

impl GrowthBound {
    /// Whether the bound is sound by construction (given a valid Lipschitz constant or Metzler matrix).
    pub fn is_sound(&self) -> bool {
        !matches!(self, GrowthBound::PaperLiteral { .. })
    }

    /// The short name used in world files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            GrowthBound::Metzler => "metzler",
            GrowthBound::Scalar { .. } => "scalar",
            GrowthBound::PaperLiteral { .. } => "paper",
        }
    }
}

/// What happens when an over-approximation box leaves the domain (THEORY.md 7.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Overflow {
    /// The input is inadmissible at that cell (SCOTS; Reissig's overflow symbol). Sound.
    Inadmissible,
    /// The part outside the domain is ignored. UNSOUND: the concrete state may leave X unnoticed.
    /// The mode the paper's Figure 2 appears to use.
    Clip,
}

impl Overflow {
    /// The short name used in world files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Overflow::Inadmissible => "inadmissible",
            Overflow::Clip => "clip",
        }
    }
}

/// How the nominal solution's error is covered (issue 13 item 8, issue 29).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integration {
    /// RK4 with `nominal_substeps` steps, and `integration_margin` added to every radius for its
    /// error. Sound if the margin covers that error, which `check` estimates by a finer RK4 and
    /// does not prove (SCOTS does the same).
    Rk4,
    /// The same RK4, and a proven bound of its error ([`crate::model::validated`]) added to
    /// every radius: the reach box is a proof, not an estimate. Needs the Metzler growth bound
    /// and a system with the Taylor and rounding arithmetic of its vector field. The default,
    /// as in world files.
    #[default]
    Validated,
}

impl Integration {
    /// The short name used in world files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Integration::Rk4 => "rk4",
            Integration::Validated => "validated",
        }
    }
}

/// Parameters of the delay-free abstraction.
#[derive(Debug, Clone, PartialEq)]
pub struct AbstractionParams {
    /// Sampling period tau, s.
    pub tau_secs: f64,
    /// RK4 substeps of the nominal trajectory over one period.
    pub nominal_substeps: usize,
    /// Where the nominal trajectory starts.
    pub nominal_start: NominalStart,
    /// The growth bound.
    pub growth_bound: GrowthBound,
    /// Overflow semantics.
    pub overflow: Overflow,
    /// Componentwise disturbance bound `w` of `x' ∈ f(x, u) + [[-w, w]]` (model mismatch).
    pub disturbance: Vec<f64>,
    /// Added to every radius to cover the error of the nominal RK4 (state units).
    pub integration_margin: f64,
    /// How the nominal solution is computed: RK4 plus the margin, or a validated enclosure.
    pub integration: Integration,
    /// State coordinates that neither the vector field nor the growth bound depends on (the
    /// vehicle's x and y): cells that differ only in them share one nominal displacement and one
    /// radius per input, integrated once per class ([`crate::abstraction::invariance`]). Empty:
    /// every cell is integrated.
    pub invariant_coordinates: Vec<usize>,
    /// Cells that the specification avoids in every mode get no transitions (SCOTS's `avoid`
    /// argument): they can never be winning, so no controller changes; the stored relation and
    /// its counts do. Applied by the jobs that know the specification.
    pub skip_avoided_cells: bool,
}

impl AbstractionParams {
    /// Whether this configuration is sound by construction (sound growth bound and overflow).
    pub fn is_sound(&self) -> bool {
        self.growth_bound.is_sound() && self.overflow == Overflow::Inadmissible
    }
}
