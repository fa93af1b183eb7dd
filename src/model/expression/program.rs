//! Expressions compiled to one flat program for all components of f: each operation writes one
//! register, reading earlier ones, so that an evaluation is a single pass over a slice with no
//! tree walk and no allocation. Parameters and constants are folded at compile time (as
//! intervals too, so that a folded `1/3` stays an enclosure of the real number), and a
//! subexpression that occurs twice (`sin(x1)` in two components) is computed once.
//!
//! Three evaluations: in `f64` (the vector field), in intervals with outward rounding (an
//! enclosure of f over a box), and in intervals with forward-mode derivatives with respect to
//! the states (an enclosure of the Jacobian over a box, from which the growth bound's Metzler
//! matrix is read).

use std::collections::HashMap;
use std::ops::Neg;

use super::parse::{Ast, BinaryOp};
use super::{ExpressionError, Names};

use crate::math::interval::Interval;
use crate::model::validated::Scalar;

/// The functions of one argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Function {
    /// `sin`.
    Sin,
    /// `cos`.
    Cos,
    /// `tan`.
    Tan,
    /// `atan`.
    Atan,
    /// `exp`.
    Exp,
    /// `log`, the natural logarithm.
    Log,
    /// `sqrt`.
    Sqrt,
    /// `abs`.
    Abs,
    /// `tanh`.
    Tanh,
}

impl Function {
    /// The function of a name, and its number of arguments (`min`, `max`: two).
    fn of(name: &str) -> Option<Function> {
        Some(match name {
            "sin" => Function::Sin,
            "cos" => Function::Cos,
            "tan" => Function::Tan,
            "atan" => Function::Atan,
            "exp" => Function::Exp,
            "log" => Function::Log,
            "sqrt" => Function::Sqrt,
            "abs" => Function::Abs,
            "tanh" => Function::Tanh,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Function::Sin => "sin",
            Function::Cos => "cos",
            Function::Tan => "tan",
            Function::Atan => "atan",
            Function::Exp => "exp",
            Function::Log => "log",
            Function::Sqrt => "sqrt",
            Function::Abs => "abs",
            Function::Tanh => "tanh",
        }
    }

    fn apply(self, x: f64) -> f64 {
        match self {
            Function::Sin => x.sin(),
            Function::Cos => x.cos(),
            Function::Tan => x.tan(),
            Function::Atan => x.atan(),
            Function::Exp => x.exp(),
            Function::Log => x.ln(),
            Function::Sqrt => x.sqrt(),
            Function::Abs => x.abs(),
            Function::Tanh => x.tanh(),
        }
    }

    /// The interval image, `None` where undefined somewhere on `x`.
    fn enclose(self, x: Interval) -> Option<Interval> {
        match self {
            Function::Sin => Some(x.sin()),
            Function::Cos => Some(x.cos()),
            Function::Tan => x.tan(),
            Function::Atan => Some(x.atan()),
            Function::Exp => Some(x.exp()),
            Function::Log => x.ln(),
            Function::Sqrt => x.sqrt(),
            Function::Abs => Some(x.abs()),
            Function::Tanh => Some(x.tanh()),
        }
    }

    /// An enclosure of `g'(y)` for every `y` in `x` (of the generalized gradient, `[-1, 1]`, for
    /// `abs` at 0); `None` where it is unbounded or undefined.
    fn derivative(self, x: Interval) -> Option<Interval> {
        let one = Interval::point(1.0);
        match self {
            Function::Sin => Some(x.cos()),
            Function::Cos => Some(x.sin().neg()),
            Function::Tan => x.tan().map(|t| one + t.square()),
            Function::Atan => one.checked_div(one + x.square()),
            Function::Exp => Some(x.exp()),
            Function::Log => one.checked_div(x),
            Function::Sqrt => x.sqrt().and_then(|s| one.checked_div(s.scale(2.0))),
            Function::Abs => Some(if x.lo > 0.0 {
                one
            } else if x.hi < 0.0 {
                one.neg()
            } else {
                Interval::new(-1.0, 1.0)
            }),
            Function::Tanh => Some(one - x.tanh().square()),
        }
    }
}

/// One operation; registers are indices of earlier operations.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    /// A constant: the `f64` the vector field uses, and an enclosure of the real number.
    Const(f64, Interval),
    State(u32),
    Input(u32),
    Neg(u32),
    Binary(BinaryOp, u32, u32),
    Power(u32, i32),
    Unary(Function, u32),
    Min(u32, u32),
    Max(u32, u32),
}

/// The operation's identity for sharing common subexpressions (constants by their bits).
fn key(op: &Op) -> (u8, u64, u64, u64) {
    match *op {
        Op::Const(v, i) => (0, v.to_bits(), i.lo.to_bits(), i.hi.to_bits()),
        Op::State(s) => (1, s.into(), 0, 0),
        Op::Input(s) => (2, s.into(), 0, 0),
        Op::Neg(a) => (3, a.into(), 0, 0),
        Op::Binary(op, a, b) => (4, a.into(), b.into(), op as u64),
        Op::Power(a, n) => (5, a.into(), n as u64, 0),
        Op::Unary(f, a) => (6, a.into(), f as u64, 0),
        Op::Min(a, b) => (7, a.into(), b.into(), 0),
        Op::Max(a, b) => (8, a.into(), b.into(), 0),
    }
}

/// An operation as the `f64` evaluation runs it: one flat match (no second dispatch on the
/// operator or the function, which an interpreter pays for in mispredicted jumps), 16 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Code {
    Const(f64),
    State(u32),
    Input(u32),
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Power(u32, i32),
    Sin(u32),
    Cos(u32),
    Tan(u32),
    Atan(u32),
    Exp(u32),
    Log(u32),
    Sqrt(u32),
    Abs(u32),
    Tanh(u32),
    Min(u32, u32),
    Max(u32, u32),
}

impl Code {
    /// The operand of a libm function (worth remembering), if this is one.
    pub(super) fn transcendental_operand(self) -> Option<u32> {
        match self {
            Code::Sin(a)
            | Code::Cos(a)
            | Code::Tan(a)
            | Code::Atan(a)
            | Code::Exp(a)
            | Code::Log(a)
            | Code::Tanh(a) => Some(a),
            _ => None,
        }
    }

    fn of(op: Op) -> Code {
        match op {
            Op::Const(c, _) => Code::Const(c),
            Op::State(s) => Code::State(s),
            Op::Input(i) => Code::Input(i),
            Op::Neg(a) => Code::Neg(a),
            Op::Binary(BinaryOp::Add, a, b) => Code::Add(a, b),
            Op::Binary(BinaryOp::Sub, a, b) => Code::Sub(a, b),
            Op::Binary(BinaryOp::Mul, a, b) => Code::Mul(a, b),
            Op::Binary(BinaryOp::Div, a, b) => Code::Div(a, b),
            Op::Power(a, n) => Code::Power(a, n),
            Op::Unary(f, a) => match f {
                Function::Sin => Code::Sin(a),
                Function::Cos => Code::Cos(a),
                Function::Tan => Code::Tan(a),
                Function::Atan => Code::Atan(a),
                Function::Exp => Code::Exp(a),
                Function::Log => Code::Log(a),
                Function::Sqrt => Code::Sqrt(a),
                Function::Abs => Code::Abs(a),
                Function::Tanh => Code::Tanh(a),
            },
            Op::Min(a, b) => Code::Min(a, b),
            Op::Max(a, b) => Code::Max(a, b),
        }
    }

    /// The value from the registers before it: the same operations as [`Function::apply`] and
    /// [`binary`], so the same bits.
    #[inline(always)]
    pub(super) fn value(self, x: &[f64], u: &[f64], registers: &[f64]) -> f64 {
        let v = |a: u32| registers[a as usize];
        match self {
            Code::Const(c) => c,
            Code::State(s) => x[s as usize],
            Code::Input(i) => u[i as usize],
            Code::Neg(a) => -v(a),
            Code::Add(a, b) => v(a) + v(b),
            Code::Sub(a, b) => v(a) - v(b),
            Code::Mul(a, b) => v(a) * v(b),
            Code::Div(a, b) => v(a) / v(b),
            Code::Power(a, n) => v(a).powi(n),
            Code::Sin(a) => v(a).sin(),
            Code::Cos(a) => v(a).cos(),
            Code::Tan(a) => v(a).tan(),
            Code::Atan(a) => v(a).atan(),
            Code::Exp(a) => v(a).exp(),
            Code::Log(a) => v(a).ln(),
            Code::Sqrt(a) => v(a).sqrt(),
            Code::Abs(a) => v(a).abs(),
            Code::Tanh(a) => v(a).tanh(),
            Code::Min(a, b) => v(a).min(v(b)),
            Code::Max(a, b) => v(a).max(v(b)),
        }
    }
}

/// Where an operation came from, for errors: the component of f and the column.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Origin {
    component: usize,
    column: usize,
}

/// A compiled system of expressions.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    ops: Vec<Op>,
    origins: Vec<Origin>,
    /// The operations that read no state (constants, inputs and what depends only on them), and
    /// those that do, as [`Code`] with their target registers: a flow computes the first once
    /// per period ([`Program::eval_fixed`]).
    fixed: Vec<(u32, Code)>,
    varying: Vec<(u32, Code)>,
    /// The register of each component of f.
    outputs: Vec<u32>,
    states: usize,
}

/// Compiles the parsed components against the names.
pub(super) fn compile(asts: &[(Ast, usize)], names: &Names) -> Result<Program, ExpressionError> {
    let mut c =
        Compiler { names, ops: Vec::new(), origins: Vec::new(), shared: HashMap::new(), component: 0 };
    let mut outputs = Vec::new();
    for (ast, component) in asts {
        c.component = *component;
        outputs.push(c.node(ast, 1)?);
    }
    let program = Program {
        ops: c.ops,
        origins: c.origins,
        fixed: Vec::new(),
        varying: Vec::new(),
        outputs,
        states: names.states.len(),
    };
    Ok(program.pruned().split())
}

/// The registers an operation reads.
fn operands(op: &Op) -> Vec<u32> {
    match *op {
        Op::Const(..) | Op::State(_) | Op::Input(_) => Vec::new(),
        Op::Neg(a) | Op::Power(a, _) | Op::Unary(_, a) => vec![a],
        Op::Binary(_, a, b) | Op::Min(a, b) | Op::Max(a, b) => vec![a, b],
    }
}

/// `op` with its operands renumbered.
fn renumbered(op: Op, new: &[u32]) -> Op {
    let n = |a: u32| new[a as usize];
    match op {
        Op::Neg(a) => Op::Neg(n(a)),
        Op::Power(a, e) => Op::Power(n(a), e),
        Op::Unary(f, a) => Op::Unary(f, n(a)),
        Op::Binary(o, a, b) => Op::Binary(o, n(a), n(b)),
        Op::Min(a, b) => Op::Min(n(a), n(b)),
        Op::Max(a, b) => Op::Max(n(a), n(b)),
        leaf => leaf,
    }
}

struct Compiler<'a> {
    names: &'a Names,
    ops: Vec<Op>,
    origins: Vec<Origin>,
    shared: HashMap<(u8, u64, u64, u64), u32>,
    component: usize,
}

impl Compiler<'_> {
    fn error(&self, column: usize, message: String) -> ExpressionError {
        ExpressionError { component: Some(self.component), column: Some(column), message }
    }

    /// The register of `op`, shared if an equal one exists.
    fn push(&mut self, op: Op, column: usize) -> u32 {
        let k = key(&op);
        if let Some(&r) = self.shared.get(&k) {
            return r;
        }
        let r = self.ops.len() as u32;
        self.ops.push(op);
        self.origins.push(Origin { component: self.component, column });
        self.shared.insert(k, r);
        r
    }

    fn constant(&self, r: u32) -> Option<(f64, Interval)> {
        match self.ops[r as usize] {
            Op::Const(v, i) => Some((v, i)),
            _ => None,
        }
    }

    /// `op` on constant operands, folded; `None` if an operand is not constant or the result
    /// is undefined (left to evaluation, which reports it with its origin).
    fn fold(&self, op: &Op) -> Option<Op> {
        let c = |r: u32| self.constant(r);
        let (value, interval) = match *op {
            Op::Neg(a) => c(a).map(|(v, i)| (-v, i.neg()))?,
            Op::Binary(b, x, y) => {
                let ((v, i), (w, j)) = (c(x)?, c(y)?);
                (binary(b, v, w), binary_interval(b, i, j)?)
            }
            Op::Power(a, n) => c(a).and_then(|(v, i)| Some((v.powi(n), i.powi(n)?)))?,
            Op::Unary(f, a) => c(a).and_then(|(v, i)| Some((f.apply(v), f.enclose(i)?)))?,
            Op::Min(x, y) => c(x).zip(c(y)).map(|((v, i), (w, j))| (v.min(w), i.min(j)))?,
            Op::Max(x, y) => c(x).zip(c(y)).map(|((v, i), (w, j))| (v.max(w), i.max(j)))?,
            _ => return None,
        };
        value.is_finite().then_some(Op::Const(value, interval))
    }

    fn emit(&mut self, op: Op, column: usize) -> u32 {
        let op = self.fold(&op).unwrap_or(op);
        self.push(op, column)
    }

    /// Compiles a node; `column` is its parent's, for nodes that carry none.
    fn node(&mut self, ast: &Ast, column: usize) -> Result<u32, ExpressionError> {
        Ok(match ast {
            Ast::Number(v) => self.push(Op::Const(*v, Interval::point(*v)), column),
            Ast::Name { name, column } => self.name(name, *column)?,
            Ast::Neg { operand, column } => {
                let a = self.node(operand, *column)?;
                self.emit(Op::Neg(a), *column)
            }
            Ast::Binary { op, left, right, column } => {
                let (a, b) = (self.node(left, *column)?, self.node(right, *column)?);
                self.emit(Op::Binary(*op, a, b), *column)
            }
            Ast::Power { base, exponent, column } => {
                let a = self.node(base, *column)?;
                self.emit(Op::Power(a, *exponent), *column)
            }
            Ast::Call { name, column, args } => self.call(name, *column, args)?,
        })
    }

    fn name(&mut self, name: &str, column: usize) -> Result<u32, ExpressionError> {
        let names = self.names;
        if let Some(i) = names.states.iter().position(|s| s == name) {
            return Ok(self.push(Op::State(i as u32), column));
        }
        if let Some(i) = names.inputs.iter().position(|s| s == name) {
            return Ok(self.push(Op::Input(i as u32), column));
        }
        if let Some((_, v)) = names.parameters.iter().find(|(p, _)| p == name) {
            return Ok(self.push(Op::Const(*v, Interval::point(*v)), column));
        }
        if name == "pi" {
            let pi = std::f64::consts::PI;
            // The double below pi and the next one hold the real number.
            return Ok(self.push(Op::Const(pi, Interval::new(pi, pi.next_up())), column));
        }
        if Function::of(name).is_some() || name == "min" || name == "max" {
            return Err(self.error(column, format!("`{name}` is a function: write {name}(...)")));
        }
        Err(self.error(column, format!("unknown name `{name}`; the names are {}", names.listed())))
    }

    fn call(&mut self, name: &str, column: usize, args: &[Ast]) -> Result<u32, ExpressionError> {
        let arity = if name == "min" || name == "max" { 2 } else { 1 };
        let function = Function::of(name);
        if function.is_none() && arity == 1 {
            return Err(self.error(
                column,
                format!(
                    "unknown function `{name}`; the functions are sin, cos, tan, atan, exp, log, sqrt, abs, tanh (one argument) and min, max (two)"
                ),
            ));
        }
        if args.len() != arity {
            return Err(self.error(
                column,
                format!(
                    "{name} takes {arity} argument{}, found {}",
                    if arity == 1 { "" } else { "s" },
                    args.len()
                ),
            ));
        }
        let regs = args.iter().map(|a| self.node(a, column)).collect::<Result<Vec<u32>, _>>()?;
        let op = match (function, name) {
            (Some(f), _) => Op::Unary(f, regs[0]),
            (None, "min") => Op::Min(regs[0], regs[1]),
            _ => Op::Max(regs[0], regs[1]),
        };
        Ok(self.emit(op, column))
    }
}

fn binary(op: BinaryOp, a: f64, b: f64) -> f64 {
    match op {
        BinaryOp::Add => a + b,
        BinaryOp::Sub => a - b,
        BinaryOp::Mul => a * b,
        BinaryOp::Div => a / b,
    }
}

fn binary_interval(op: BinaryOp, a: Interval, b: Interval) -> Option<Interval> {
    Some(match op {
        BinaryOp::Add => a + b,
        BinaryOp::Sub => a - b,
        BinaryOp::Mul => a * b,
        BinaryOp::Div => a.checked_div(b)?,
    })
}

/// An enclosure of a value and of its derivatives with respect to the states (`None`: zero by
/// construction, so that a component's Jacobian keeps its exact zeros).
#[derive(Debug, Clone)]
struct Dual {
    value: Interval,
    gradient: Vec<Option<Interval>>,
}

/// `a + b` of optional derivatives.
fn plus(a: Option<Interval>, b: Option<Interval>) -> Option<Interval> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a + b),
        (a, None) => a,
        (None, b) => b,
    }
}

impl Program {
    /// The program without the operations no output needs (the operands that constant folding
    /// replaced), registers renumbered in the same order.
    fn pruned(self) -> Program {
        let mut live = vec![false; self.ops.len()];
        for &o in &self.outputs {
            live[o as usize] = true;
        }
        for r in (0..self.ops.len()).rev() {
            if live[r] {
                for a in operands(&self.ops[r]) {
                    live[a as usize] = true;
                }
            }
        }
        let mut new = vec![0u32; self.ops.len()];
        let (mut ops, mut origins) = (Vec::new(), Vec::new());
        for r in (0..self.ops.len()).filter(|&r| live[r]) {
            new[r] = ops.len() as u32;
            ops.push(renumbered(self.ops[r], &new));
            origins.push(self.origins[r]);
        }
        let outputs = self.outputs.iter().map(|&o| new[o as usize]).collect();
        Program { ops, origins, outputs, ..self }
    }

    /// The program with its operations sorted into those that read a state and those that do not.
    fn split(mut self) -> Program {
        let mut varies = vec![false; self.ops.len()];
        for r in 0..self.ops.len() {
            varies[r] = matches!(self.ops[r], Op::State(_))
                || operands(&self.ops[r]).iter().any(|&a| varies[a as usize]);
        }
        let (varying, fixed): (Vec<u32>, Vec<u32>) =
            (0..self.ops.len() as u32).partition(|&r| varies[r as usize]);
        let code = |r: &u32| (*r, Code::of(self.ops[*r as usize]));
        let (fixed, varying) = (fixed.iter().map(code).collect(), varying.iter().map(code).collect());
        self.fixed = fixed;
        self.varying = varying;
        self
    }

    /// The number of operations (registers) an evaluation writes.
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Whether the program is empty (a system with no states).
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// The number of components of f.
    pub fn components(&self) -> usize {
        self.outputs.len()
    }

    /// The states the components read: `reads[i][j]` whether component `i` depends on state `j`.
    pub fn reads(&self) -> Vec<Vec<bool>> {
        let mut reads: Vec<Vec<bool>> = Vec::with_capacity(self.ops.len());
        for op in &self.ops {
            let mut r = vec![false; self.states];
            if let Op::State(s) = *op {
                r[s as usize] = true;
            }
            for a in operands(op) {
                for (x, y) in r.iter_mut().zip(&reads[a as usize]) {
                    *x |= *y;
                }
            }
            reads.push(r);
        }
        self.outputs.iter().map(|&o| reads[o as usize].clone()).collect()
    }

    /// f(x, u) into `dx`, with `registers` (at least [`Program::len`] long) as scratch.
    pub fn eval(&self, x: &[f64], u: &[f64], dx: &mut [f64], registers: &mut [f64]) {
        self.eval_fixed(u, registers);
        self.eval_varying(x, u, dx, registers);
    }

    /// The registers that read no state, for the input `u`: once per period of a flow.
    pub fn eval_fixed(&self, u: &[f64], registers: &mut [f64]) {
        for &(r, code) in &self.fixed {
            registers[r as usize] = code.value(&[], u, registers);
        }
    }

    /// f(x, u) into `dx`, after [`Program::eval_fixed`] for the same `u`: the same bits as
    /// [`Program::eval`], each operation computed from the same operands.
    pub fn eval_varying(&self, x: &[f64], u: &[f64], dx: &mut [f64], registers: &mut [f64]) {
        for &(r, code) in &self.varying {
            registers[r as usize] = code.value(x, u, registers);
        }
        self.outputs_into(dx, registers);
    }

    /// The operations that read no state, with their registers.
    pub(super) fn fixed(&self) -> &[(u32, Code)] {
        &self.fixed
    }

    /// The operations that read the state, with their registers, in order.
    pub(super) fn varying(&self) -> &[(u32, Code)] {
        &self.varying
    }

    /// The register of each component of f.
    pub(super) fn outputs(&self) -> &[u32] {
        &self.outputs
    }

    fn outputs_into(&self, dx: &mut [f64], registers: &[f64]) {
        for (d, &o) in dx.iter_mut().zip(&self.outputs) {
            *d = registers[o as usize];
        }
    }

    fn undefined(&self, r: usize, what: &str) -> ExpressionError {
        let o = self.origins[r];
        ExpressionError { component: Some(o.component), column: Some(o.column), message: what.to_string() }
    }

    /// What an operation that failed on intervals is, in words.
    fn refusal(&self, r: usize, derivative: bool) -> ExpressionError {
        let what = match self.ops[r] {
            Op::Binary(BinaryOp::Div, ..) => "a division by an interval that holds 0".to_string(),
            Op::Power(_, n) if n < 0 => format!("a negative power (^{n}) of an interval that holds 0"),
            Op::Unary(f, _) if derivative => {
                format!("{}, whose derivative is unbounded or undefined there", f.name())
            }
            Op::Unary(Function::Tan, _) => "tan across a pole (pi/2 + k pi)".to_string(),
            Op::Unary(f, _) => format!("{} of an interval that reaches outside its domain", f.name()),
            _ => "an operation undefined on the box".to_string(),
        };
        self.undefined(r, &what)
    }

    /// An enclosure of f over the box `x` for inputs in the box `u`, with outward rounding; an
    /// error naming the operation (component, column) where f is undefined somewhere on it.
    pub fn enclose(&self, x: &[Interval], u: &[Interval]) -> Result<Vec<Interval>, ExpressionError> {
        let mut registers: Vec<Interval> = Vec::with_capacity(self.ops.len());
        for (r, op) in self.ops.iter().enumerate() {
            let v = |a: u32| registers[a as usize];
            let value = match *op {
                Op::Const(_, i) => Some(i),
                Op::State(s) => Some(x[s as usize]),
                Op::Input(i) => Some(u[i as usize]),
                Op::Neg(a) => Some(v(a).neg()),
                Op::Binary(op, a, b) => binary_interval(op, v(a), v(b)),
                Op::Power(a, n) => v(a).powi(n),
                Op::Unary(f, a) => f.enclose(v(a)),
                Op::Min(a, b) => Some(v(a).min(v(b))),
                Op::Max(a, b) => Some(v(a).max(v(b))),
            };
            registers.push(value.filter(|i| i.is_finite()).ok_or_else(|| self.refusal(r, false))?);
        }
        Ok(self.outputs.iter().map(|&o| registers[o as usize]).collect())
    }

    /// f in any arithmetic ([`Scalar`]): every operation of the program, the same as
    /// [`Program::eval`] performs in `f64` (the folded constants as their doubles and the real
    /// numbers they enclose).
    pub fn eval_scalar<S: Scalar>(&self, x: &[S], u: &[S], dx: &mut [S]) {
        let mut registers: Vec<S> = Vec::with_capacity(self.ops.len());
        for op in &self.ops {
            let v = |a: u32| registers[a as usize];
            let value = match *op {
                Op::Const(c, i) => S::folded(c, i),
                Op::State(s) => x[s as usize],
                Op::Input(i) => u[i as usize],
                Op::Neg(a) => -v(a),
                Op::Binary(BinaryOp::Add, a, b) => v(a) + v(b),
                Op::Binary(BinaryOp::Sub, a, b) => v(a) - v(b),
                Op::Binary(BinaryOp::Mul, a, b) => v(a) * v(b),
                Op::Binary(BinaryOp::Div, a, b) => v(a) / v(b),
                Op::Power(a, n) => v(a).powi(n),
                Op::Unary(f, a) => match f {
                    Function::Sin => v(a).sin(),
                    Function::Cos => v(a).cos(),
                    Function::Tan => v(a).tan(),
                    Function::Atan => v(a).atan(),
                    Function::Exp => v(a).exp(),
                    Function::Log => v(a).ln(),
                    Function::Sqrt => v(a).sqrt(),
                    Function::Abs => v(a).abs(),
                    Function::Tanh => v(a).tanh(),
                },
                Op::Min(a, b) => v(a).min(v(b)),
                Op::Max(a, b) => v(a).max(v(b)),
            };
            registers.push(value);
        }
        for (d, &o) in dx.iter_mut().zip(&self.outputs) {
            *d = registers[o as usize];
        }
    }

    /// Enclosures of f and of its Jacobian `∂f_i/∂x_j` over the box `x` for inputs in the box
    /// `u`, by forward-mode differentiation in intervals; `jacobian[i][j]` is `None` where
    /// component `i` does not depend on state `j` at all.
    pub fn jacobian(&self, x: &[Interval], u: &[Interval]) -> Result<JacobianEnclosure, ExpressionError> {
        let mut registers: Vec<Dual> = Vec::with_capacity(self.ops.len());
        for r in 0..self.ops.len() {
            let dual = self
                .dual(r, &registers, x, u)
                .filter(|d| d.value.is_finite() && d.gradient.iter().flatten().all(|g| g.is_finite()));
            registers.push(dual.ok_or_else(|| self.refusal(r, true))?);
        }
        let values = self.outputs.iter().map(|&o| registers[o as usize].value).collect();
        let jacobian = self.outputs.iter().map(|&o| registers[o as usize].gradient.clone()).collect();
        Ok(JacobianEnclosure { values, jacobian })
    }

    /// Register `r`'s value and derivatives from the earlier ones.
    fn dual(&self, r: usize, regs: &[Dual], x: &[Interval], u: &[Interval]) -> Option<Dual> {
        let zero = || vec![None; self.states];
        let map = |d: &Dual, value: Interval, factor: Interval| Dual {
            value,
            gradient: d.gradient.iter().map(|g| g.map(|g| g * factor)).collect(),
        };
        Some(match self.ops[r] {
            Op::Const(_, i) => Dual { value: i, gradient: zero() },
            Op::Input(i) => Dual { value: u[i as usize], gradient: zero() },
            Op::State(s) => {
                let mut gradient = zero();
                gradient[s as usize] = Some(Interval::point(1.0));
                Dual { value: x[s as usize], gradient }
            }
            Op::Neg(a) => {
                let a = &regs[a as usize];
                Dual {
                    value: a.value.neg(),
                    gradient: a.gradient.iter().map(|g| g.map(Interval::neg)).collect(),
                }
            }
            Op::Binary(op, a, b) => binary_dual(op, &regs[a as usize], &regs[b as usize])?,
            Op::Power(a, n) => {
                let a = &regs[a as usize];
                let factor =
                    if n == 0 { Interval::point(0.0) } else { a.value.powi(n - 1)?.scale(f64::from(n)) };
                map(a, a.value.powi(n)?, factor)
            }
            Op::Unary(f, a) => {
                let a = &regs[a as usize];
                map(a, f.enclose(a.value)?, f.derivative(a.value)?)
            }
            Op::Min(a, b) => select(&regs[a as usize], &regs[b as usize], true),
            Op::Max(a, b) => select(&regs[a as usize], &regs[b as usize], false),
        })
    }
}

/// The derivative rules of `+ - * /`.
fn binary_dual(op: BinaryOp, a: &Dual, b: &Dual) -> Option<Dual> {
    let (va, vb) = (a.value, b.value);
    let combine =
        |fa: &dyn Fn(Interval) -> Interval, fb: &dyn Fn(Interval) -> Interval| -> Vec<Option<Interval>> {
            a.gradient.iter().zip(&b.gradient).map(|(ga, gb)| plus(ga.map(fa), gb.map(fb))).collect()
        };
    Some(match op {
        BinaryOp::Add => Dual { value: va + vb, gradient: combine(&|g| g, &|g| g) },
        BinaryOp::Sub => Dual { value: va - vb, gradient: combine(&|g| g, &|g| g.neg()) },
        BinaryOp::Mul => Dual { value: va * vb, gradient: combine(&|g| g * vb, &|g| g * va) },
        BinaryOp::Div => {
            // (a/b)' = (a' - (a/b) b') / b.
            let q = va.checked_div(vb)?;
            let numerator = combine(&|g| g, &|g| (g * q).neg());
            let gradient = numerator
                .into_iter()
                .map(|g| g.map(|g| g.checked_div(vb)).map_or(Some(None), |d| d.map(Some)));
            Dual { value: q, gradient: gradient.collect::<Option<Vec<_>>>()? }
        }
    })
}

/// `min` (or `max`): the operand certainly below (above) on the whole box, else the hull of
/// both operands' derivatives, which holds the generalized gradient where they cross.
fn select(a: &Dual, b: &Dual, min: bool) -> Dual {
    let value = if min { a.value.min(b.value) } else { a.value.max(b.value) };
    let (a_below, b_below) = (a.value.hi < b.value.lo, b.value.hi < a.value.lo);
    let chosen = match (a_below, b_below, min) {
        (true, _, true) | (_, true, false) => Some(a),
        (_, true, true) | (true, _, false) => Some(b),
        _ => None,
    };
    if let Some(d) = chosen {
        return Dual { value, gradient: d.gradient.clone() };
    }
    let zero = Interval::point(0.0);
    let gradient = a
        .gradient
        .iter()
        .zip(&b.gradient)
        .map(|(ga, gb)| match (ga, gb) {
            (None, None) => None,
            (ga, gb) => Some(ga.unwrap_or(zero).hull(gb.unwrap_or(zero))),
        })
        .collect();
    Dual { value, gradient }
}

/// What [`Program::jacobian`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct JacobianEnclosure {
    /// An enclosure of each component of f.
    pub values: Vec<Interval>,
    /// `jacobian[i][j]` encloses `∂f_i/∂x_j`; `None` where f_i does not read x_j.
    pub jacobian: Vec<Vec<Option<Interval>>>,
}
