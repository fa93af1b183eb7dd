//! An expression system as [`Dynamics`]: the vector field from the compiled program, and a growth
//! bound derived, not written by hand.
//!
//! The growth bound of Reissig, Weber & Rungger (2017, Thm. VIII.5) needs a Metzler matrix `L(u)`
//! with `L_ii >= sup ∂f_i/∂x_i` and `L_ij >= sup |∂f_i/∂x_j|` over a convex set holding every
//! solution that starts in the domain, over one sampling period. [`ExpressionSystem::prepare`]
//! finds that set per input: a box `E` with `D + [0, tau] F(E) ⊆ E` (Picard–Lindelöf, by interval
//! iteration from the domain `D`), and reads `L(u)` off the interval Jacobian over `E`. The same
//! program, as Taylor series and as a running error analysis, gives `integration = "validated"`
//! its proof (`model::validated`).

use std::collections::HashMap;

use nalgebra::DMatrix;

use super::kernel::Kernel;
use super::lanes::LaneScratch;
use super::{ExpressionError, Names, Program, compile};
use crate::math::interval::Interval;
use crate::math::{BoxN, Rk4};
use crate::model::Dynamics;
use crate::model::validated::{Rounded, Scalar, Series, apriori_box};

/// Registers kept on the stack for [`Dynamics::rhs`]; longer programs use a buffer per thread.
const STACK_REGISTERS: usize = 64;

thread_local! {
    static REGISTERS: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
    static FLOW: std::cell::RefCell<FlowScratch> = std::cell::RefCell::new(FlowScratch::default());
}

/// What the flows of one thread reuse from call to call: the one-state flow's registers and
/// remembered libm arguments, and the lanes' scratch.
#[derive(Debug, Default)]
struct FlowScratch {
    registers: Vec<f64>,
    memo: Vec<Option<u64>>,
    lanes: LaneScratch,
}

/// A system `x' = f(x, u)` written as expressions.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpressionSystem {
    names: Names,
    sources: Vec<String>,
    program: Program,
    /// `L(u)` per input (keyed by the input's bits), from [`ExpressionSystem::prepare`].
    growth: HashMap<Vec<u64>, DMatrix<f64>>,
    /// The program specialised to each prepared input (`kernel.rs`), with the input's bits.
    kernels: Vec<(Vec<u64>, Kernel)>,
}

/// Why a growth bound could not be derived: where f (or its Jacobian) is undefined, or that no
/// enclosure of one period's solutions was found.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthFailure {
    /// The input.
    pub input: Vec<f64>,
    /// The region that was being enclosed (the domain, or the box reached from it).
    pub region: BoxN,
    /// Which: `the domain` (enclosing one period's solutions from it) or `the box one period
    /// reaches from the domain` (the Jacobian over it).
    pub region_is: &'static str,
    /// Why.
    pub error: ExpressionError,
}

fn bits(u: &[f64]) -> Vec<u64> {
    u.iter().map(|v| v.to_bits()).collect()
}

fn points(u: &[f64]) -> Vec<Interval> {
    u.iter().map(|&v| Interval::point(v)).collect()
}

impl ExpressionSystem {
    /// Compiles `f` (one expression per state) against the names. The growth bound is derived
    /// later, by [`ExpressionSystem::prepare`], once the domain, the inputs and tau are known.
    pub fn new(names: Names, f: &[String]) -> Result<ExpressionSystem, ExpressionError> {
        let program = compile(f, &names)?;
        Ok(ExpressionSystem {
            names,
            sources: f.to_vec(),
            program,
            growth: HashMap::new(),
            kernels: Vec::new(),
        })
    }

    /// The names.
    pub fn names(&self) -> &Names {
        &self.names
    }

    /// The expressions as written.
    pub fn sources(&self) -> &[String] {
        &self.sources
    }

    /// The compiled program.
    pub fn program(&self) -> &Program {
        &self.program
    }

    /// Derives `L(u)` for every input in `inputs`: the interval Jacobian over a box that holds
    /// every solution from `domain` over `tau_secs`. An error names the input and the region where
    /// f or its Jacobian is undefined, or says that no such box was found.
    pub fn prepare<'a>(
        &mut self,
        domain: &BoxN,
        inputs: impl Iterator<Item = &'a [f64]>,
        tau_secs: f64,
    ) -> Result<(), Box<GrowthFailure>> {
        for u in inputs {
            let l = self.derive_growth(domain, u, tau_secs)?;
            self.growth.insert(bits(u), l);
            self.kernels.push((bits(u), self.program.kernel(u)));
        }
        Ok(())
    }

    /// Runs `run` with the program specialised to `u`: the prepared input's kernel, or one made
    /// now for an input that was not prepared.
    fn with_kernel<T>(&self, u: &[f64], run: impl FnOnce(&Kernel) -> T) -> T {
        let prepared = self
            .kernels
            .iter()
            .find(|(key, _)| key.len() == u.len() && key.iter().zip(u).all(|(k, v)| *k == v.to_bits()));
        match prepared {
            Some((_, kernel)) => run(kernel),
            None => run(&self.program.kernel(u)),
        }
    }

    /// `L(u)` over the solutions from `domain` in one period of `tau_secs`.
    pub fn derive_growth(
        &self,
        domain: &BoxN,
        u: &[f64],
        tau_secs: f64,
    ) -> Result<DMatrix<f64>, Box<GrowthFailure>> {
        let fail = |region: &BoxN, region_is: &'static str, error: ExpressionError| {
            Box::new(GrowthFailure { input: u.to_vec(), region: region.clone(), region_is, error })
        };
        let (on_domain, on_reach) = ("the domain", "the box one period reaches from the domain");
        let on_iterate = "a box the interval iteration of one period's solutions reached from the domain (the solutions need not reach it: a shorter abstraction.tau_secs, or a state set farther from where f is undefined, may avoid it)";
        let box_u = points(u);
        let reach = self.period_enclosure(domain, &box_u, tau_secs).map_err(|(at, e)| {
            let at = BoxN::new(at.iter().map(|i| i.lo).collect(), at.iter().map(|i| i.hi).collect());
            if at == *domain { fail(domain, on_domain, e) } else { fail(&at, on_iterate, e) }
        })?.ok_or_else(|| {
            let message = format!(
                "no box holds one period's solutions from the domain (the interval iteration did not settle in up to {MAX_PIECES} pieces of the period): shorten abstraction.tau_secs or shrink the state set"
            );
            fail(domain, on_domain, ExpressionError { component: None, column: None, message })
        })?;
        // Widened by a fiftieth of its width (and a little more), so that the matrix also holds
        // on the slightly different boxes of validated integration's substeps.
        let reach: Vec<Interval> = reach.iter().map(|i| i.inflated(0.02, 1e-6)).collect();
        let region = BoxN::new(reach.iter().map(|i| i.lo).collect(), reach.iter().map(|i| i.hi).collect());
        let j = self.program.jacobian(&reach, &box_u).map_err(|e| fail(&region, on_reach, e))?;
        let n = self.names.states.len();
        Ok(DMatrix::from_fn(n, n, |i, k| match j.jacobian[i][k] {
            None => 0.0,
            Some(d) if i == k => d.hi,
            Some(d) => d.lo.abs().max(d.hi.abs()),
        }))
    }
}

/// The most pieces [`ExpressionSystem::period_enclosure`] cuts a period into.
const MAX_PIECES: usize = 64;

impl ExpressionSystem {
    /// A box holding every solution from `domain` over `[0, tau]`: one Picard enclosure over the
    /// whole period if it settles, else the hull of enclosures over 2, 4, ... equal pieces,
    /// each piece starting from the previous piece's enclosure (which holds its end states). A
    /// damped or fast system, whose interval iteration over a long period grows faster than it
    /// settles, settles over short pieces. An error carries the box f was undefined on.
    fn period_enclosure(
        &self,
        domain: &BoxN,
        u: &[Interval],
        tau_secs: f64,
    ) -> Result<Option<Vec<Interval>>, (Vec<Interval>, ExpressionError)> {
        let mut pieces = 1;
        while pieces <= MAX_PIECES {
            let h = tau_secs / pieces as f64;
            let mut start = domain.intervals();
            let mut hull = start.clone();
            let mut settled = true;
            for _ in 0..pieces {
                match apriori_box(&start, h, |e| self.program.enclose(e, u).map_err(|err| (e.to_vec(), err)))?
                {
                    Some(e) => {
                        hull = hull.iter().zip(&e).map(|(a, b)| a.hull(*b)).collect();
                        start = e;
                    }
                    None => {
                        settled = false;
                        break;
                    }
                }
            }
            if settled {
                return Ok(Some(hull));
            }
            pieces *= 2;
        }
        Ok(None)
    }
}

impl Dynamics for ExpressionSystem {
    fn name(&self) -> &str {
        "expression"
    }

    fn state_dim(&self) -> usize {
        self.names.states.len()
    }

    fn input_dim(&self) -> usize {
        self.names.inputs.len()
    }

    fn rhs(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let len = self.program.len();
        if len <= STACK_REGISTERS {
            let mut registers = [0.0; STACK_REGISTERS];
            self.program.eval(x, u, dx, &mut registers[..len]);
        } else {
            REGISTERS.with(|r| {
                let mut r = r.borrow_mut();
                r.resize(len, 0.0);
                self.program.eval(x, u, dx, &mut r);
            });
        }
    }

    /// RK4 of the program specialised to `u` (`kernel.rs`: what reads no state computed once per
    /// period, not four times per substep, and the terms `u` switches off dropped), with libm
    /// calls on an unchanged argument remembered: the values of the generic RK4 of
    /// [`Dynamics::rhs`] (the same bits, but for the sign of a zero and a 0 times an infinity
    /// the kernel leaves out).
    fn flow(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, rk4: &mut Rk4) {
        self.with_kernel(u, |kernel| {
            FLOW.with(|scratch| {
                let mut scratch = scratch.borrow_mut();
                let FlowScratch { registers, memo, .. } = &mut *scratch;
                registers.resize(kernel.len, 0.0);
                memo.clear();
                memo.resize(kernel.len, None);
                kernel.set_constants(registers);
                let cell = std::cell::RefCell::new((registers, memo));
                rk4.integrate(
                    |x, dx| {
                        let (registers, memo) = &mut *cell.borrow_mut();
                        kernel.eval_memo(x, u, dx, registers, memo)
                    },
                    x,
                    duration_secs,
                    substeps,
                );
            })
        });
    }

    /// [`ExpressionSystem::flow`] on [`LANES`](crate::model::LANES) states at once, each
    /// operation decoded once for all of them (`lanes.rs`): the same bits per lane as `flow`.
    fn flow_lanes(&self, x: &mut [f64], u: &[f64], duration_secs: f64, substeps: usize, _: &mut Rk4) {
        self.with_kernel(u, |kernel| {
            FLOW.with(|scratch| {
                kernel.flow_lanes(x, u, duration_secs, substeps, &mut scratch.borrow_mut().lanes)
            })
        });
    }

    /// `L(u)` from [`ExpressionSystem::prepare`]. For an input it was not prepared for (none of
    /// the library's callers asks for one), a matrix of infinities: no growth bound is claimed,
    /// and every cell's reach box is the whole space.
    fn growth_matrix(&self, u: &[f64]) -> DMatrix<f64> {
        let n = self.state_dim();
        self.growth.get(&bits(u)).cloned().unwrap_or_else(|| DMatrix::from_element(n, n, f64::INFINITY))
    }

    fn derivative_bound(&self, region: &BoxN, u: &[f64]) -> Option<Vec<f64>> {
        let f = self.program.enclose(&region.intervals(), &points(u)).ok()?;
        Some(f.iter().map(|i| i.lo.abs().max(i.hi.abs())).collect())
    }

    fn field_series(&self, x: &[Series], u: &[f64], dx: &mut [Series]) -> bool {
        self.program.eval_scalar(x, &u.iter().map(|v| Series::num(*v)).collect::<Vec<_>>(), dx);
        true
    }

    fn field_rounded(&self, x: &[Rounded], u: &[f64], dx: &mut [Rounded]) -> bool {
        self.program.eval_scalar(x, &u.iter().map(|v| Rounded::num(*v)).collect::<Vec<_>>(), dx);
        true
    }

    /// The interval Jacobian over `region` within `L(u)` (which was read off the Jacobian over
    /// one period's solutions from the domain).
    fn growth_matrix_holds(&self, region: &[Interval], u: &[f64]) -> bool {
        let l = self.growth_matrix(u);
        let Ok(j) = self.program.jacobian(region, &points(u)) else { return false };
        j.jacobian.iter().enumerate().all(|(i, row)| {
            row.iter().enumerate().all(|(k, d)| match d {
                None => true,
                Some(d) if i == k => d.hi <= l[(i, k)],
                Some(d) => d.lo.abs().max(d.hi.abs()) <= l[(i, k)],
            })
        })
    }

    fn parameters(&self) -> Vec<(String, f64)> {
        self.names.parameters.clone()
    }

    fn state_names(&self) -> Vec<String> {
        self.names.states.clone()
    }

    fn input_names(&self) -> Vec<String> {
        self.names.inputs.clone()
    }

    fn expressions(&self) -> Option<Vec<String>> {
        Some(self.sources.clone())
    }
}
