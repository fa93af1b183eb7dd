//! The program specialised to one input, as the abstraction's flows run it: the operations that
//! read no state are computed once and become constants, and the terms the input switches off
//! are dropped. A product with a factor that is 0 for this input is 0, a product with a factor 1
//! is the other factor, a sum or difference with a 0 term is the other term, and an operation
//! whose operands are all constants is a constant; what no component of f reads any more is
//! pruned. DC-DC's modes, written `(2 - u) * (...) + (u - 1) * (...)`, so run one mode's affine
//! field, not both multiplied by 0 and 1.
//!
//! The values are f's, as real numbers, wherever f is finite; they can differ from the full
//! program's [`Dynamics::rhs`] only in the sign of a zero (`x + 0` for `x = -0`), and where the
//! full program multiplies an infinite or undefined value by 0 (which the kernel leaves out,
//! the product being 0). The interval programs (enclosures, growth bound, validated mode) are
//! never specialised.
//!
//! [`Dynamics::rhs`]: crate::model::Dynamics::rhs

use super::lanes::Lanes;
use super::program::{Code, Program};
use crate::model::LANES;

/// The program for one input: constants to set in the registers, the operations that read the
/// state (in order, on the full program's registers), and the register of each component.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Kernel {
    /// The full program's register count.
    pub(super) len: usize,
    constants: Vec<(u32, f64)>,
    varying: Vec<Step>,
    outputs: Vec<u32>,
}

/// One step of a kernel: an operation into its register, or the sine and the cosine of one
/// argument into theirs by one `sin_cos` (the vehicle's `cos(a + theta)` and `sin(a + theta)`:
/// one libm call for both, as the hand-written vehicle makes).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Run(u32, Code),
    SinCos { argument: u32, sin: u32, cos: u32 },
}

impl Step {
    /// The register the step is placed at (the first it writes) and the argument whose bits
    /// the memo compares, for a libm call.
    fn register(self) -> u32 {
        match self {
            Step::Run(r, _) => r,
            Step::SinCos { sin, cos, .. } => sin.min(cos),
        }
    }
}

/// The steps of `run` with each pair of `sin(a)` and `cos(a)` on the same register fused into
/// one [`Step::SinCos`] at the first of the two.
fn fused(run: &[(u32, Code)]) -> Vec<Step> {
    let partner = |i: usize| {
        let (_, code) = run[i];
        run.iter().enumerate().skip(i + 1).find_map(|(j, &(r, other))| match (code, other) {
            (Code::Sin(a), Code::Cos(b)) if a == b => Some((j, run[i].0, r, a)),
            (Code::Cos(a), Code::Sin(b)) if a == b => Some((j, r, run[i].0, a)),
            _ => None,
        })
    };
    let mut taken = vec![false; run.len()];
    let mut steps = Vec::with_capacity(run.len());
    for i in 0..run.len() {
        if taken[i] {
            continue;
        }
        match partner(i).filter(|(j, ..)| !taken[*j]) {
            Some((j, sin, cos, argument)) => {
                taken[j] = true;
                steps.push(Step::SinCos { argument, sin, cos });
            }
            None => steps.push(Step::Run(run[i].0, run[i].1)),
        }
    }
    steps
}

/// What an operation becomes when some of its operands are known.
enum Simplified {
    /// Another register's value.
    Alias(u32),
    /// A constant.
    Known(f64),
    /// An operation to run.
    Run(Code),
}

impl Code {
    /// The registers it reads.
    fn operands(self) -> [Option<u32>; 2] {
        match self {
            Code::Const(_) | Code::State(_) | Code::Input(_) => [None, None],
            Code::Add(a, b)
            | Code::Sub(a, b)
            | Code::Mul(a, b)
            | Code::Div(a, b)
            | Code::Min(a, b)
            | Code::Max(a, b) => [Some(a), Some(b)],
            Code::Neg(a)
            | Code::Power(a, _)
            | Code::Sin(a)
            | Code::Cos(a)
            | Code::Tan(a)
            | Code::Atan(a)
            | Code::Exp(a)
            | Code::Log(a)
            | Code::Sqrt(a)
            | Code::Abs(a)
            | Code::Tanh(a) => [Some(a), None],
        }
    }

    /// The same operation on the registers `rename` gives for its operands.
    fn renamed(self, rename: impl Fn(u32) -> u32) -> Code {
        let r = &rename;
        match self {
            Code::Const(_) | Code::State(_) | Code::Input(_) => self,
            Code::Add(a, b) => Code::Add(r(a), r(b)),
            Code::Sub(a, b) => Code::Sub(r(a), r(b)),
            Code::Mul(a, b) => Code::Mul(r(a), r(b)),
            Code::Div(a, b) => Code::Div(r(a), r(b)),
            Code::Min(a, b) => Code::Min(r(a), r(b)),
            Code::Max(a, b) => Code::Max(r(a), r(b)),
            Code::Neg(a) => Code::Neg(r(a)),
            Code::Power(a, n) => Code::Power(r(a), n),
            Code::Sin(a) => Code::Sin(r(a)),
            Code::Cos(a) => Code::Cos(r(a)),
            Code::Tan(a) => Code::Tan(r(a)),
            Code::Atan(a) => Code::Atan(r(a)),
            Code::Exp(a) => Code::Exp(r(a)),
            Code::Log(a) => Code::Log(r(a)),
            Code::Sqrt(a) => Code::Sqrt(r(a)),
            Code::Abs(a) => Code::Abs(r(a)),
            Code::Tanh(a) => Code::Tanh(r(a)),
        }
    }

    /// The operation with what is known of its operands (module documentation).
    fn simplified(self, known: &[Option<f64>]) -> Simplified {
        let k = |a: u32| known[a as usize];
        let zero = |a: u32| k(a) == Some(0.0);
        let one = |a: u32| k(a) == Some(1.0);
        match self {
            Code::Mul(a, b) if zero(a) || zero(b) => Simplified::Known(0.0),
            Code::Mul(a, b) if one(a) => Simplified::Alias(b),
            Code::Mul(a, b) | Code::Div(a, b) if one(b) => Simplified::Alias(a),
            Code::Add(a, b) if zero(a) => Simplified::Alias(b),
            Code::Add(a, b) | Code::Sub(a, b) if zero(b) => Simplified::Alias(a),
            Code::Sub(a, b) if zero(a) => Simplified::Run(Code::Neg(b)),
            code => match code.operands() {
                [Some(a), b] if k(a).is_some() && b.is_none_or(|b| k(b).is_some()) => {
                    // The operation on two registers holding the operands' values.
                    let registers = [k(a).unwrap_or(0.0), b.and_then(k).unwrap_or(0.0)];
                    let local = code.renamed(|r| u32::from(r != a));
                    Simplified::Known(local.value(&[], &[], &registers))
                }
                _ => Simplified::Run(code),
            },
        }
    }
}

/// `sin_cos` on every lane whose argument's bits differ from the previous call's (`memo`).
#[inline(always)]
fn sin_cos_lanes(argument: &Lanes, sines: &mut Lanes, cosines: &mut Lanes, memo: &mut [Option<u64>; LANES]) {
    for lane in 0..LANES {
        let bits = argument[lane].to_bits();
        if memo[lane] != Some(bits) {
            memo[lane] = Some(bits);
            (sines[lane], cosines[lane]) = argument[lane].sin_cos();
        }
    }
}

impl Program {
    /// The program specialised to the input `u` (module documentation).
    pub(super) fn kernel(&self, u: &[f64]) -> Kernel {
        let len = self.len();
        let mut values = vec![0.0; len];
        self.eval_fixed(u, &mut values);
        let mut known: Vec<Option<f64>> = vec![None; len];
        for &(r, _) in self.fixed() {
            known[r as usize] = Some(values[r as usize]);
        }
        let mut alias: Vec<u32> = (0..len as u32).collect();
        let mut run = Vec::new();
        for &(r, code) in self.varying() {
            match code.renamed(|a| alias[a as usize]).simplified(&known) {
                Simplified::Alias(a) => alias[r as usize] = a,
                Simplified::Known(value) => known[r as usize] = Some(value),
                Simplified::Run(code) => run.push((r, code)),
            }
        }
        let outputs: Vec<u32> = self.outputs().iter().map(|&o| alias[o as usize]).collect();
        // Keep what a component reads, from the outputs back.
        let mut live = vec![false; len];
        for &o in &outputs {
            live[o as usize] = true;
        }
        let mut varying = Vec::new();
        for &(r, code) in run.iter().rev() {
            if live[r as usize] {
                code.operands().into_iter().flatten().for_each(|a| live[a as usize] = true);
                varying.push((r, code));
            }
        }
        varying.reverse();
        let varying = fused(&varying);
        let constants =
            (0..len).filter(|&r| live[r]).filter_map(|r| known[r].map(|value| (r as u32, value))).collect();
        Kernel { len, constants, varying, outputs }
    }
}

impl Kernel {
    /// The components of f.
    pub(super) fn components(&self) -> usize {
        self.outputs.len()
    }

    /// The operations it runs per evaluation of f.
    #[cfg(test)]
    pub(super) fn operations(&self) -> usize {
        self.varying.len()
    }

    /// Sets the constants in `registers` (at least [`Kernel::len`] long).
    pub(super) fn set_constants(&self, registers: &mut [f64]) {
        for &(r, value) in &self.constants {
            registers[r as usize] = value;
        }
    }

    /// [`Kernel::set_constants`] on every lane.
    pub(super) fn set_constants_lanes(&self, registers: &mut [Lanes]) {
        for &(r, value) in &self.constants {
            registers[r as usize] = [value; LANES];
        }
    }

    /// f(x, u) into `dx` for the input `u` it was made for, with the constants set in `registers`; a libm function whose argument
    /// has the bits it had at the previous call keeps its value (`memo`, all `None` at first).
    pub(super) fn eval_memo(
        &self,
        x: &[f64],
        u: &[f64],
        dx: &mut [f64],
        registers: &mut [f64],
        memo: &mut [Option<u64>],
    ) {
        for &step in &self.varying {
            let remembered = match step {
                Step::Run(_, code) => code.transcendental_operand(),
                Step::SinCos { argument, .. } => Some(argument),
            };
            if let Some(a) = remembered {
                let (bits, r) = (registers[a as usize].to_bits(), step.register() as usize);
                if memo[r] == Some(bits) {
                    continue;
                }
                memo[r] = Some(bits);
            }
            match step {
                Step::Run(r, code) => registers[r as usize] = code.value(x, u, registers),
                Step::SinCos { argument, sin, cos } => {
                    (registers[sin as usize], registers[cos as usize]) =
                        registers[argument as usize].sin_cos();
                }
            }
        }
        for (d, &o) in dx.iter_mut().zip(&self.outputs) {
            *d = registers[o as usize];
        }
    }

    /// [`Kernel::eval_memo`] on every lane (`lanes.rs`).
    pub(super) fn eval_lanes(
        &self,
        x: &[Lanes],
        u: &[f64],
        dx: &mut [Lanes],
        registers: &mut [Lanes],
        memo: &mut [[Option<u64>; LANES]],
    ) {
        for &step in &self.varying {
            // Operands precede their operation in the program.
            let r = step.register() as usize;
            let (before, after) = registers.split_at_mut(r);
            match step {
                Step::Run(_, code) => code.lanes(x, u, before, &mut after[0], &mut memo[r]),
                Step::SinCos { argument, sin, cos } => {
                    let (first, rest) = after.split_first_mut().expect("the step's register");
                    let other = &mut rest[(sin.max(cos) as usize) - r - 1];
                    let (sines, cosines) = if (sin as usize) == r { (first, other) } else { (other, first) };
                    sin_cos_lanes(&before[argument as usize], sines, cosines, &mut memo[r]);
                }
            }
        }
        for (d, &o) in dx.iter_mut().zip(&self.outputs) {
            *d = registers[o as usize];
        }
    }
}
