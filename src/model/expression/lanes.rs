//! The program on [`LANES`] states at once, for [`Dynamics::flow_lanes`]: each operation is
//! decoded once and applied to every lane, so the interpreter's dispatch is paid once per
//! `LANES` states and the lanes' arithmetic is independent work the processor overlaps. Each lane
//! computes exactly what [`Kernel::eval_memo`] computes for its state (the same
//! operations on the same operands, in the same order), so the flow of a lane has the same bits
//! as the one-state flow; a test holds it to that.
//!
//! [`Dynamics::flow_lanes`]: crate::model::Dynamics::flow_lanes

use super::kernel::Kernel;
use super::program::Code;
use crate::math::rk4_fixed_lanes;
use crate::model::LANES;

/// One register (or state component) across the lanes.
pub(super) type Lanes = [f64; LANES];

/// What a flow on lanes reuses from one call to the next: lane registers, the remembered arguments of libm calls, and the RK4 stages.
#[derive(Debug, Default)]
pub(super) struct LaneScratch {
    registers: Vec<Lanes>,
    memo: Vec<[Option<u64>; LANES]>,
    stages: Vec<Lanes>,
}

impl Code {
    /// [`Code::value`] on every lane; a libm function keeps a lane's value where that lane's
    /// argument has the bits it had at the previous call (`memo`).
    #[inline(always)]
    pub(super) fn lanes(
        self,
        x: &[Lanes],
        u: &[f64],
        registers: &[Lanes],
        out: &mut Lanes,
        memo: &mut [Option<u64>; LANES],
    ) {
        let v = |a: u32| &registers[a as usize];
        let unary = |out: &mut Lanes, a: u32, f: fn(f64) -> f64| {
            for (o, a) in out.iter_mut().zip(v(a)) {
                *o = f(*a);
            }
        };
        let binary = |out: &mut Lanes, a: u32, b: u32, f: fn(f64, f64) -> f64| {
            for ((o, a), b) in out.iter_mut().zip(v(a)).zip(v(b)) {
                *o = f(*a, *b);
            }
        };
        let remembered = |out: &mut Lanes, memo: &mut [Option<u64>; LANES], a: u32, f: fn(f64) -> f64| {
            for ((o, a), m) in out.iter_mut().zip(v(a)).zip(memo.iter_mut()) {
                let bits = a.to_bits();
                if *m != Some(bits) {
                    *m = Some(bits);
                    *o = f(*a);
                }
            }
        };
        match self {
            Code::Const(c) => *out = [c; LANES],
            Code::State(s) => *out = x[s as usize],
            Code::Input(i) => *out = [u[i as usize]; LANES],
            Code::Neg(a) => unary(out, a, |a| -a),
            Code::Add(a, b) => binary(out, a, b, |a, b| a + b),
            Code::Sub(a, b) => binary(out, a, b, |a, b| a - b),
            Code::Mul(a, b) => binary(out, a, b, |a, b| a * b),
            Code::Div(a, b) => binary(out, a, b, |a, b| a / b),
            Code::Power(a, n) => {
                for (o, a) in out.iter_mut().zip(v(a)) {
                    *o = a.powi(n);
                }
            }
            Code::Sin(a) => remembered(out, memo, a, f64::sin),
            Code::Cos(a) => remembered(out, memo, a, f64::cos),
            Code::Tan(a) => remembered(out, memo, a, f64::tan),
            Code::Atan(a) => remembered(out, memo, a, f64::atan),
            Code::Exp(a) => remembered(out, memo, a, f64::exp),
            Code::Log(a) => remembered(out, memo, a, f64::ln),
            Code::Tanh(a) => remembered(out, memo, a, f64::tanh),
            Code::Sqrt(a) => unary(out, a, f64::sqrt),
            Code::Abs(a) => unary(out, a, f64::abs),
            Code::Min(a, b) => binary(out, a, b, f64::min),
            Code::Max(a, b) => binary(out, a, b, f64::max),
        }
    }
}

impl Kernel {
    /// The flow of `x' = f(x, u)` over `duration_secs` in `substeps` RK4 steps of the lanes
    /// `x` (lane `k` in `x[k * n..(k + 1) * n]`), in place, for the input `u` the kernel was made
    /// for: the stages of [`crate::math::rk4_fixed_lanes`] (the same bits per lane as
    /// [`crate::math::Rk4::integrate`] with [`Kernel::eval_memo`]). Up to four components the stages are arrays of a size known at compile time (the loops
    /// unrolled, nothing bounds-checked); beyond, slices.
    pub(super) fn flow_lanes(
        &self,
        x: &mut [f64],
        u: &[f64],
        duration_secs: f64,
        substeps: usize,
        scratch: &mut LaneScratch,
    ) {
        match self.components() {
            1 => self.flow_lanes_of::<1>(x, u, duration_secs, substeps, scratch),
            2 => self.flow_lanes_of::<2>(x, u, duration_secs, substeps, scratch),
            3 => self.flow_lanes_of::<3>(x, u, duration_secs, substeps, scratch),
            4 => self.flow_lanes_of::<4>(x, u, duration_secs, substeps, scratch),
            _ => self.flow_lanes_dynamic(x, u, duration_secs, substeps, scratch),
        }
    }

    /// [`Kernel::flow_lanes`] with `N` components: [`rk4_fixed_lanes`] itself.
    fn flow_lanes_of<const N: usize>(
        &self,
        x: &mut [f64],
        u: &[f64],
        duration_secs: f64,
        substeps: usize,
        scratch: &mut LaneScratch,
    ) {
        scratch.prepare(self, 0);
        let mut state = [[0.0; LANES]; N];
        gather(x, &mut state);
        let scratch = std::cell::RefCell::new(scratch);
        rk4_fixed_lanes::<N, LANES>(
            |x, dx| {
                let scratch = &mut **scratch.borrow_mut();
                self.eval_lanes(x, u, dx, &mut scratch.registers, &mut scratch.memo)
            },
            &mut state,
            duration_secs,
            substeps,
        );
        scatter(&state, x);
    }

    /// [`Kernel::flow_lanes`] on a dimension known only at run time.
    // Six arrays of lanes advance in lockstep; indices read more plainly than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    fn flow_lanes_dynamic(
        &self,
        x: &mut [f64],
        u: &[f64],
        duration_secs: f64,
        substeps: usize,
        scratch: &mut LaneScratch,
    ) {
        let n = self.components();
        scratch.prepare(self, n);
        let mut stages = std::mem::take(&mut scratch.stages);
        let (state, rest) = stages.split_at_mut(n);
        let (tmp, rest) = rest.split_at_mut(n);
        let (k1, rest) = rest.split_at_mut(n);
        let (k2, rest) = rest.split_at_mut(n);
        let (k3, k4) = rest.split_at_mut(n);
        gather(x, state);
        #[allow(clippy::needless_range_loop)]
        let axpy = |tmp: &mut [Lanes], x: &[Lanes], a: f64, k: &[Lanes]| {
            for ((t, x), k) in tmp.iter_mut().zip(x).zip(k) {
                for lane in 0..LANES {
                    t[lane] = x[lane] + a * k[lane];
                }
            }
        };
        let (registers, memo) = (&mut scratch.registers, &mut scratch.memo);
        let steps = substeps.max(1);
        let h = duration_secs / steps as f64;
        for _ in 0..steps {
            self.eval_lanes(state, u, k1, registers, memo);
            axpy(tmp, state, 0.5 * h, k1);
            self.eval_lanes(tmp, u, k2, registers, memo);
            axpy(tmp, state, 0.5 * h, k2);
            self.eval_lanes(tmp, u, k3, registers, memo);
            axpy(tmp, state, h, k3);
            self.eval_lanes(tmp, u, k4, registers, memo);
            for i in 0..n {
                for lane in 0..LANES {
                    state[i][lane] +=
                        h / 6.0 * (k1[i][lane] + 2.0 * k2[i][lane] + 2.0 * k3[i][lane] + k4[i][lane]);
                }
            }
        }
        scatter(state, x);
        scratch.stages = stages;
    }
}

/// The states `x` (lane `k` in `x[k * n..(k + 1) * n]`) into one array of lanes per component.
fn gather(x: &[f64], state: &mut [Lanes]) {
    for (lane, values) in x.chunks_exact(state.len()).enumerate() {
        for (s, v) in state.iter_mut().zip(values) {
            s[lane] = *v;
        }
    }
}

/// [`gather`] undone: each lane's components back into `x`.
fn scatter(state: &[Lanes], x: &mut [f64]) {
    for (lane, values) in x.chunks_exact_mut(state.len()).enumerate() {
        for (v, s) in values.iter_mut().zip(state) {
            *v = s[lane];
        }
    }
}

impl LaneScratch {
    /// Sized for `kernel` with stages for `n` state components, its constants on every lane, and
    /// nothing remembered.
    fn prepare(&mut self, kernel: &Kernel, n: usize) {
        self.registers.resize(kernel.len, [0.0; LANES]);
        self.memo.clear();
        self.memo.resize(kernel.len, [None; LANES]);
        self.stages.resize(6 * n, [0.0; LANES]);
        kernel.set_constants_lanes(&mut self.registers);
    }
}
