//! The predictor controller for long input delays (THEORY.md 9.11 (b)), generalized: a
//! controller whose size does not grow as `|U|^d`. It predicts the first `k` of the `d` periods
//! of input delay and solves the last `d - k` exactly (`k = d`, the default, is THEORY.md's
//! predictor over the delay-free game; `k = 0` would be the exact model).
//!
//! **Prediction.** The controller knows the cell it measured and the `d` inputs it sent that
//! have not been applied. The *inner* model is the implicit time-delay model with `d - k` pending
//! inputs ([`ShiftRegister`]; with `k = d` the delay-free relation of (cell, applied input)). Its
//! state `(c; q_1..q_{d-k})` at time `t + i tau` has the `d - k` inputs the plant applies next,
//! which at `i <= k` are all known now: `p_{i+1}..p_{i+d-k}`. So the controller computes the
//! *prediction*: the (inner state, mode) pairs the plant may be in `k` periods on, when the input
//! it chooses now becomes the inner model's choice, reached from the measured state by the first
//! `k` pending inputs, each pair's mode advanced on arrival as the closed loop advances it (and
//! the cycles a repeating sequence completes on the way counted).
//!
//! **The choice.** A pair ranks by (cycles completed on its path, most first; modes left in the
//! cycle, fewest first; its worst-case steps-to-go in its mode in the inner model's game),
//! compared in that order. The rank of a prediction is its worst pair's. The controller sends the
//! input whose moved prediction (each inner state's successors under it, modes advanced) has the
//! best worst rank among the inputs that keep every moved pair in its mode's domain; if there is
//! none, the run ends with its own outcome (`no_common_input`). The prediction made at the next
//! instant is contained in the moved one (its measured cell is one of the cells this one was
//! predicted from, and its inner states' newest input is the one sent), so the plant, when each
//! input applies, is in a state of the prediction it was chosen for, and stays in the domains.
//!
//! **The guarantee** is not the choice's: the worst rank need not decrease at every instant
//! (requiring it, as a Lyapunov function, proved far too strict: the cells of a prediction rarely
//! share an input that is progress for each). It is [`certify`]'s: it explores, forward from the
//! initial state, every configuration (cell, mode, pending inputs) the closed loop can reach under
//! the controller's choices, and the predictor is a guarantee exactly when every one has an input
//! to send and admissible pending inputs, and no cycle of configurations completes no cycle of the
//! specification (then every run meets each waypoint in turn: a finite graph whose edges without
//! progress form no cycle). Otherwise it is labelled not a guarantee. Sees only cell, state and
//! input ids.

use std::collections::VecDeque;

use crate::abstraction::shift_register::ShiftRegister;
use crate::abstraction::system::TransitionSystem;
use crate::abstraction::{InputId, InputSet};
use crate::error::{Error, Result};
use crate::space::grid::CellId;
use crate::synthesis::controller::Controller;

/// Why no input could be sent.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum PredictionFailure {
    /// A pending input is inadmissible at a predicted cell (the plant may leave the domain).
    Inadmissible {
        /// The cell measured.
        cell: u32,
        /// The pending input.
        input: u32,
    },
    /// No input keeps every moved predicted pair in its mode's domain (module documentation).
    NoCommonInput {
        /// The number of predicted (state, mode) pairs.
        pairs: usize,
    },
    /// The configurations the closed loop can reach contain a cycle that completes no cycle of
    /// the specification: some run may go round it forever ([`certify`] only).
    NoProgress {
        /// Configurations on such cycles (or leading only into them).
        configurations: usize,
    },
}

impl PredictionFailure {
    /// What failed, in words.
    pub fn describe(&self) -> String {
        match self {
            PredictionFailure::NoCommonInput { pairs } => format!(
                "no input keeps in their domains all {pairs} (state, mode) pairs the plant may be in when it applies"
            ),
            PredictionFailure::NoProgress { configurations } => format!(
                "{configurations} reachable configurations lie on cycles that complete no waypoint cycle"
            ),
            PredictionFailure::Inadmissible { cell, input } => {
                format!("pending input {input} may leave the domain on the way from cell {cell}")
            }
        }
    }
}

/// The (inner state, mode, cycles completed) triples of a prediction, ascending.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prediction {
    /// The pairs with the cycles their paths completed.
    pub pairs: Vec<(CellId, usize, u32)>,
}

/// The mode after arriving in `node` in `mode`, as the closed loop advances it
/// (`crate::sim`: every completed waypoint advances, a repeating sequence wraps to its first
/// mode and stops there for the instant), with whether it wrapped; `None` when the last
/// waypoint of a sequence that does not repeat is reached (the specification is met).
pub fn advance_counting(controller: &Controller, mode: usize, node: CellId) -> Option<(usize, bool)> {
    let mut mode = mode;
    for _ in 0..controller.n_modes() {
        if controller.safety || !controller.completes(mode, node) {
            return Some((mode, false));
        }
        if mode + 1 < controller.n_modes() {
            mode += 1;
            continue;
        }
        return controller.repeat.then_some((0, true));
    }
    Some((mode, false))
}

/// [`advance_counting`] without the wrap.
pub fn advance(controller: &Controller, mode: usize, node: CellId) -> Option<usize> {
    advance_counting(controller, mode, node).map(|(m, _)| m)
}

/// The predicted periods `k` of a register serving a delay of `pending` inputs.
fn predicted(register: &ShiftRegister, pending: &[InputId]) -> usize {
    pending.len() - register.shape().n_pending
}

/// The inner state the closed loop is in at a measured cell with `pending` inputs (oldest first):
/// the cell with the next `d - k` of them.
pub fn node(register: &ShiftRegister, cell: CellId, pending: &[InputId]) -> CellId {
    register.node(cell, &pending[..register.shape().n_pending])
}

/// The pairs `k` periods on, from `cell` in `mode` with the `pending` inputs (oldest first);
/// pairs whose path met the specification are left out.
pub fn predict(
    register: &ShiftRegister,
    controller: &Controller,
    cell: CellId,
    mode: usize,
    pending: &[InputId],
) -> std::result::Result<Prediction, PredictionFailure> {
    let relation = register.relation();
    let inner = register.shape().n_pending;
    let mut cells = vec![(cell, mode, 0)];
    for i in 0..predicted(register, pending) {
        let tail = &pending[i + 1..i + 1 + inner];
        let mut next = Vec::new();
        for (c, m, wraps) in &cells {
            let post = relation.post(*c, pending[i]);
            if post.is_empty() {
                return Err(PredictionFailure::Inadmissible { cell: cell.0, input: pending[i].0 });
            }
            next.extend(post.iter().filter_map(|s| {
                let (m, wrapped) = advance_counting(controller, *m, register.node(s, tail))?;
                Some((s, m, wraps + u32::from(wrapped)))
            }));
        }
        next.sort_unstable();
        next.dedup();
        cells = next;
    }
    let tail = &pending[pending.len() - inner..];
    let mut pairs: Vec<(CellId, usize, u32)> =
        cells.into_iter().map(|(c, m, w)| (register.node(c, tail), m, w)).collect();
    pairs.sort_unstable();
    Ok(Prediction { pairs })
}

/// Every pair moved by the chosen `input` in the inner model, modes advanced, ascending; `None`
/// if `input` is inadmissible at a pair's state.
fn step(
    register: &ShiftRegister,
    controller: &Controller,
    pairs: &[(CellId, usize, u32)],
    input: InputId,
) -> Option<Vec<(CellId, usize, u32)>> {
    let mut next = Vec::new();
    for (node, m, wraps) in pairs {
        if !register.is_admissible(*node, input) {
            return None;
        }
        register.for_each_successor(*node, input, &mut |s| {
            if let Some((m, wrapped)) = advance_counting(controller, *m, s) {
                next.push((s, m, wraps + u32::from(wrapped)));
            }
        });
    }
    next.sort_unstable();
    next.dedup();
    Some(next)
}

/// A pair's rank, smaller is better: (cycles completed, negated; modes left in the cycle; its
/// steps-to-go, `u32::MAX` outside its mode's domain).
type Rank = (std::cmp::Reverse<u32>, usize, u32);

fn rank(controller: &Controller, (node, mode, wraps): (CellId, usize, u32)) -> Rank {
    let value = controller.value(mode, node).unwrap_or(u32::MAX);
    (std::cmp::Reverse(wraps), controller.n_modes() - mode, value)
}

/// The worst rank of a set of pairs (`None` for an empty set: every path met the
/// specification).
fn worst(controller: &Controller, pairs: &[(CellId, usize, u32)]) -> Option<Rank> {
    pairs.iter().map(|p| rank(controller, *p)).max()
}

/// The input to send now (module documentation): among those that keep every moved pair in its
/// mode's domain, the one whose moved prediction has the best worst rank, then the smallest |u|,
/// then the lowest id; with the worst steps-to-go it leads to and the prediction (any input, the
/// smallest, when every path meets the specification first).
pub fn choose(
    register: &ShiftRegister,
    controller: &Controller,
    inputs: &InputSet,
    cell: CellId,
    mode: usize,
    pending: &[InputId],
) -> std::result::Result<(InputId, Option<u32>, Prediction), PredictionFailure> {
    let prediction = predict(register, controller, cell, mode, pending)?;
    let n_inputs = register.shape().n_inputs as u32;
    let magnitude = |u: InputId| inputs.input(u).iter().map(|v| v.abs()).fold(0.0, f64::max);
    let by_magnitude = |a: &InputId, b: &InputId| magnitude(*a).total_cmp(&magnitude(*b)).then(a.cmp(b));
    if worst(controller, &prediction.pairs).is_none() {
        let u = (0..n_inputs).map(InputId).min_by(by_magnitude).unwrap_or(InputId(0));
        return Ok((u, None, prediction));
    }
    let best = (0..n_inputs)
        .map(InputId)
        .filter_map(|u| {
            let moved = step(register, controller, &prediction.pairs, u)?;
            let then = worst(controller, &moved).unwrap_or((std::cmp::Reverse(u32::MAX), 0, 0));
            // Any input that keeps the moved prediction in its domains; the best rank first.
            (then.2 != u32::MAX).then_some((u, then))
        })
        .min_by(|a, b| a.1.cmp(&b.1).then(by_magnitude(&a.0, &b.0)));
    match best {
        Some((u, then)) => Ok((u, Some(then.2), prediction)),
        None => Err(PredictionFailure::NoCommonInput { pairs: prediction.pairs.len() }),
    }
}

/// What [`certify`] found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Certificate {
    /// Whether every reachable configuration has an input to send and admissible pending
    /// inputs, and no cycle of them completes no cycle of the specification: the predictor is
    /// then a guarantee from the initial state.
    pub holds: bool,
    /// Configurations (cell, mode, pending inputs) explored.
    pub configurations: usize,
    /// The largest prediction met, in (state, mode) pairs.
    pub largest_prediction: usize,
    /// The first configuration without an input to send, if any: its cell, mode and pending
    /// inputs, and why.
    pub failure: Option<(u32, usize, Vec<u32>, PredictionFailure)>,
    /// Whether the exploration stopped at its limit before it was complete (not certified).
    pub truncated: bool,
    /// The most configurations it finds, explored or queued (`abstraction.delay_certificate_limit`).
    pub limit: usize,
    /// Wall-clock seconds.
    pub certify_secs: f64,
}

/// The most configurations [`certify`] finds (explored or queued) by default.
pub const MAX_CONFIGURATIONS: usize = 200_000;

/// The packed key of a configuration: cell, mode, then the pending inputs.
fn key(cell: CellId, mode: usize, pending: &[InputId], n_inputs: usize) -> u128 {
    let mut k = u128::from(cell.0);
    k = k * 256 + mode as u128;
    for u in pending {
        k = k * n_inputs as u128 + u128::from(u.0);
    }
    k
}

/// A configuration on a cycle of `edges` over `n` configurations (or leading only into cycles),
/// with how many there are; `None` if the graph is acyclic (Kahn's algorithm).
fn first_on_a_cycle(n: usize, edges: &[(u32, u32)]) -> Option<(u32, usize)> {
    let mut indegree = vec![0u32; n];
    let mut out_ptr = vec![0usize; n + 1];
    for (a, b) in edges {
        indegree[*b as usize] += 1;
        out_ptr[*a as usize + 1] += 1;
    }
    for i in 0..n {
        out_ptr[i + 1] += out_ptr[i];
    }
    let mut fill = out_ptr.clone();
    let mut out = vec![0u32; edges.len()];
    for (a, b) in edges {
        out[fill[*a as usize]] = *b;
        fill[*a as usize] += 1;
    }
    let mut ready: Vec<u32> = (0..n as u32).filter(|c| indegree[*c as usize] == 0).collect();
    let mut removed = 0;
    while let Some(c) = ready.pop() {
        removed += 1;
        for next in &out[out_ptr[c as usize]..out_ptr[c as usize + 1]] {
            indegree[*next as usize] -= 1;
            if indegree[*next as usize] == 0 {
                ready.push(*next);
            }
        }
    }
    let stuck = (0..n as u32).find(|c| indegree[*c as usize] > 0)?;
    Some((stuck, n - removed))
}

/// The configuration of a packed key: cell, mode, pending inputs ([`key`]).
fn unkey(k: u128, n_pending: usize, n_inputs: usize) -> (u32, usize, Vec<u32>) {
    let mut rest = k;
    let mut pending = vec![0u32; n_pending];
    for slot in pending.iter_mut().rev() {
        *slot = (rest % n_inputs as u128) as u32;
        rest /= n_inputs as u128;
    }
    ((rest / 256) as u32, (rest % 256) as usize, pending)
}

/// Explores, breadth first from the initial configuration (the initial cell, the mode the closed
/// loop starts in there, the initial pending inputs), the configurations the closed loop can
/// reach under the predictor's choices, until it has found `max_configurations`; see the module
/// documentation. Polls the stop request every 4096 configurations.
pub fn certify(
    register: &ShiftRegister,
    controller: &Controller,
    inputs: &InputSet,
    initial: (CellId, &[InputId]),
    max_configurations: usize,
) -> Result<Certificate> {
    let start = std::time::Instant::now();
    let n_inputs = register.shape().n_inputs.max(1);
    if initial.1.len() > 12 || (n_inputs as u128).checked_pow(initial.1.len() as u32 + 1).is_none() {
        return Err(Error::invalid("delays.input_delay_secs", "too many pending inputs to certify"));
    }
    let relation = register.relation();
    let n_pending = initial.1.len();
    let mut ids = crate::abstraction::time_delay::state::KeyMap::<u32>::default();
    let mut keys: Vec<u128> = Vec::new();
    // Edges between configurations that complete no cycle of the specification.
    let mut progress_edges: Vec<(u32, u32)> = Vec::new();
    let mut queue = VecDeque::new();
    let mut certificate = Certificate {
        holds: true,
        configurations: 0,
        largest_prediction: 0,
        failure: None,
        truncated: false,
        limit: max_configurations,
        certify_secs: 0.0,
    };
    if let Some(mode) = advance(controller, 0, node(register, initial.0, initial.1)) {
        let k = key(initial.0, mode, initial.1, n_inputs);
        ids.insert(k, 0);
        keys.push(k);
        queue.push_back((0u32, initial.0, mode, initial.1.to_vec()));
    }
    let task = crate::progress::Task::new("predictor: configurations certified", 0);
    while let Some((id, cell, mode, pending)) = queue.pop_front() {
        certificate.configurations += 1;
        if certificate.configurations.is_multiple_of(4096) {
            crate::interrupt::check("the predictor's certificate")?;
            task.advance(4096);
        }
        let (input, _, prediction) = match choose(register, controller, inputs, cell, mode, &pending) {
            Ok(choice) => choice,
            Err(why) => {
                certificate.holds = false;
                certificate.failure = Some((cell.0, mode, pending.iter().map(|u| u.0).collect(), why));
                break;
            }
        };
        certificate.largest_prediction = certificate.largest_prediction.max(prediction.pairs.len());
        let mut next_pending: Vec<InputId> = pending[1..].to_vec();
        next_pending.push(input);
        for succ in relation.post(cell, pending[0]).iter() {
            let Some((next_mode, wrapped)) =
                advance_counting(controller, mode, node(register, succ, &next_pending))
            else {
                continue;
            };
            let k = key(succ, next_mode, &next_pending, n_inputs);
            let next_id = match ids.get(&k) {
                Some(next_id) => *next_id,
                None if keys.len() >= max_configurations => {
                    certificate.holds = false;
                    certificate.truncated = true;
                    queue.clear();
                    break;
                }
                None => {
                    let next_id = keys.len() as u32;
                    ids.insert(k, next_id);
                    keys.push(k);
                    queue.push_back((next_id, succ, next_mode, next_pending.clone()));
                    next_id
                }
            };
            if !wrapped {
                progress_edges.push((id, next_id));
            }
        }
    }
    if certificate.holds
        && let Some(stuck) = first_on_a_cycle(keys.len(), &progress_edges)
    {
        certificate.holds = false;
        let (cell, mode, pending) = unkey(keys[stuck.0 as usize], n_pending, n_inputs);
        let why = PredictionFailure::NoProgress { configurations: stuck.1 };
        certificate.failure = Some((cell, mode, pending, why));
    }
    certificate.certify_secs = start.elapsed().as_secs_f64();
    Ok(certificate)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::abstraction::Abstraction;
    use crate::space::quantize::{CellSet, Quantizer};
    use crate::synthesis::controller::SynthesisKind;
    use crate::synthesis::spec::AbstractSpec;

    /// A line of five cells, target {0}: input 0 moves one cell left, input 1 stays or moves left
    /// (nondeterministic), input 2 moves right. Cell 0 is absorbing under every input.
    fn line() -> Abstraction {
        let mut t = Vec::new();
        for c in 0..5u32 {
            t.push((c, 0, vec![c.saturating_sub(1)]));
            t.push((c, 1, vec![c.saturating_sub(1), c]));
            t.push((c, 2, vec![(c + 1).min(4)]));
        }
        Abstraction::from_transitions(5, 3, &t).expect("valid")
    }

    fn inputs() -> InputSet {
        let axis = Quantizer::uniform(1.0).and_then(|q| q.axis(-0.5, 2.5, CellSet::LevelsInX)).expect("axis");
        InputSet::product(&[axis]).expect("inputs")
    }

    /// The delay-free relation as an inner model without pending inputs (the predictor of
    /// THEORY.md 9.11 (b), every period predicted).
    fn inner(g: Abstraction) -> ShiftRegister {
        let m = g.n_inputs();
        ShiftRegister::new(g, m, 0, 1).expect("register")
    }

    fn controller(g: &Abstraction) -> Controller {
        let n = g.n_cells();
        let spec = AbstractSpec {
            avoid: vec![false; n],
            targets: vec![(0..n).map(|c| c == 0).collect()],
            labels: vec!["0".into()],
            repeat: false,
            safety: false,
        };
        Controller::synthesize(g, &spec, SynthesisKind::Sound).expect("synthesis")
    }

    /// By hand on the line (values 0..4 by distance, input 0 the progress): from cell 4 with
    /// pending (1, 1) the plant may be in 2, 3 or 4 when the next input applies (worst value 4);
    /// input 0 moves them to 1, 2, 3 (worst 3), input 1 keeps 4 possible, input 2 moves right.
    #[test]
    fn prediction_and_choice_by_hand() {
        let g = line();
        let c = controller(&g);
        let g = inner(g);
        let p = predict(&g, &c, CellId(4), 0, &[InputId(1), InputId(1)]).expect("admissible");
        assert_eq!(p.pairs, vec![(CellId(2), 0, 0), (CellId(3), 0, 0), (CellId(4), 0, 0)]);
        let (u, worst, _) =
            choose(&g, &c, &inputs(), CellId(4), 0, &[InputId(1), InputId(1)]).expect("input");
        assert_eq!((u, worst), (InputId(0), Some(3)));
        // From cell 1 with pending (0, 0) every path reaches the target first: no constraint.
        let (_, worst, p) =
            choose(&g, &c, &inputs(), CellId(1), 0, &[InputId(0), InputId(0)]).expect("input");
        assert!(p.pairs.is_empty() && worst.is_none());
    }

    /// Two predicted cells of value 2 whose only progress inputs differ (each other's input
    /// leads to the trap 4): no input improves the prediction. Cell 5 reaches {2, 3} under 1.
    fn split() -> Abstraction {
        let t = vec![
            (0, 0, vec![0]),
            (0, 1, vec![0]),
            (0, 2, vec![0]),
            (1, 0, vec![0]),
            (1, 1, vec![1]),
            (1, 2, vec![1]),
            (2, 0, vec![1]),
            (2, 1, vec![4]),
            (2, 2, vec![4]),
            (3, 0, vec![4]),
            (3, 1, vec![4]),
            (3, 2, vec![1]),
            (4, 0, vec![4]),
            (4, 1, vec![4]),
            (4, 2, vec![4]),
            (5, 0, vec![4]),
            (5, 1, vec![2, 3]),
            (5, 2, vec![4]),
        ];
        Abstraction::from_transitions(6, 3, &t).expect("valid")
    }

    /// The certificate explores the configurations the loop reaches and holds on the line; on
    /// the split relation it fails with the configuration that has no input to send; with too
    /// small a limit it is truncated, never certified.
    #[test]
    fn certificate_holds_or_names_the_configuration_without_a_common_input() {
        let g = line();
        let c = controller(&g);
        let g = inner(g);
        let ok = certify(&g, &c, &inputs(), (CellId(4), &[InputId(2), InputId(2)]), 1000).expect("runs");
        assert!(ok.holds && ok.configurations > 1 && ok.failure.is_none(), "{ok:?}");
        let split = split();
        let cs = controller(&split);
        let split = inner(split);
        assert_eq!(
            (cs.value(0, CellId(2)), cs.value(0, CellId(3)), cs.value(0, CellId(5))),
            (Some(2), Some(2), Some(3))
        );
        let bad = certify(&split, &cs, &inputs(), (CellId(5), &[InputId(1)]), 1000).expect("runs");
        assert!(!bad.holds, "{bad:?}");
        assert!(
            matches!(bad.failure, Some((5, 0, _, PredictionFailure::NoCommonInput { pairs: 2 }))),
            "{bad:?}"
        );
        let small = certify(&g, &c, &inputs(), (CellId(4), &[InputId(2), InputId(2)]), 1).expect("runs");
        assert!(small.truncated && !small.holds);
    }

    /// Soundness of the certificate, on random relations (4 to 40 cells, 2 or 3 inputs, 1 to 3
    /// periods of input delay, 0 to d - 1 of them solved exactly): wherever it holds, closed-loop
    /// paths always have an input to send and reach the target, the plant's cell drawn among the
    /// listed successors of the input it applies by an adversary that returns to a configuration
    /// of the path whenever it can (the rank's strict decrease forbids any return).
    #[test]
    fn certified_predictors_reach_the_target_on_every_sampled_path() {
        use crate::abstraction::shift_register::tests::random_relation;
        use crate::synthesis::shift_games::ShiftGames;
        let mut rng = crate::math::SplitMix64::new(21);
        let mut certified = 0;
        for round in 0..3000 {
            let n_cells = 4 + (rng.next_u64() % 37) as usize;
            let m = 2 + (rng.next_u64() % 2) as usize;
            let d = 1 + (rng.next_u64() % 3) as usize;
            let exact = (rng.next_u64() % d as u64) as usize;
            let register =
                ShiftRegister::new(random_relation(&mut rng, n_cells, m), m, exact, 1).expect("model");
            let spec = AbstractSpec {
                avoid: vec![false; n_cells],
                targets: vec![(0..n_cells).map(|c| c == 0).collect()],
                labels: vec!["0".into()],
                repeat: false,
                safety: false,
            };
            let controller = Controller::synthesize_with(&ShiftGames(&register), &spec, SynthesisKind::Sound)
                .expect("games");
            let axis = Quantizer::uniform(1.0).and_then(|q| q.axis(-0.5, m as f64 - 0.5, CellSet::LevelsInX));
            let inputs = InputSet::product(&[axis.expect("axis")]).expect("inputs");
            let start = CellId((rng.next_u64() % n_cells as u64) as u32);
            let pending: Vec<InputId> = (0..d).map(|_| InputId((rng.next_u64() % m as u64) as u32)).collect();
            let certificate =
                certify(&register, &controller, &inputs, (start, &pending), 100_000).expect("runs");
            if !certificate.holds {
                continue;
            }
            certified += 1;
            let limit = 4 * certificate.configurations + 2 * d + 2;
            for _ in 0..20 {
                let (mut cell, mut pending) = (start, pending.clone());
                let mut mode = advance(&controller, 0, node(&register, cell, &pending));
                let mut visited = std::collections::HashSet::new();
                let mut steps = 0;
                while let Some(m_now) = mode {
                    assert!(steps < limit, "round {round}: no progress in {limit} steps");
                    assert!(
                        visited.insert((cell, m_now, pending.clone())),
                        "round {round}: a configuration returns"
                    );
                    let (u, _, _) = choose(&register, &controller, &inputs, cell, m_now, &pending)
                        .unwrap_or_else(|e| panic!("round {round}: certified, yet {e:?}"));
                    let post = register.relation().post(cell, pending[0]).to_vec();
                    assert!(!post.is_empty(), "round {round}: a pending input leaves the domain");
                    let mut next_pending = pending[1..].to_vec();
                    next_pending.push(u);
                    let returns = |c: &CellId| {
                        advance(&controller, m_now, node(&register, *c, &next_pending))
                            .is_some_and(|m| visited.contains(&(*c, m, next_pending.clone())))
                    };
                    cell = match post.iter().find(|c| returns(c)) {
                        Some(c) => *c,
                        None => post[(rng.next_u64() % post.len() as u64) as usize],
                    };
                    pending = next_pending;
                    mode = advance(&controller, m_now, node(&register, cell, &pending));
                    steps += 1;
                }
            }
        }
        assert!(certified >= 200, "only {certified} of 3000 rounds certified");
    }
}
