//! What a controller, a closed loop and an export read of a symbolic model, whatever holds its
//! transitions: the nodes (cells of the delay-free model, states of a time-delay model), the
//! admissible inputs, the successors of a (node, input) pair and the partition cell each node
//! stands for. The explicit [`Abstraction`] store implements it, and so do the time-delay models,
//! one of which computes its successors instead of storing them
//! ([`crate::abstraction::shift_register`]). The games, which need the fastest access, are
//! written against each representation; everything else reads this.

use crate::abstraction::inputs::InputId;
use crate::abstraction::store::Abstraction;
use crate::bits::NodeSet;
use crate::space::grid::CellId;

/// A transition system `(nodes, inputs, post)` over the cells of a partition.
pub trait TransitionSystem: Sync {
    /// Number of nodes.
    fn n_nodes(&self) -> usize;

    /// Number of inputs.
    fn n_inputs(&self) -> usize;

    /// The partition cell a node stands for (the node itself for the delay-free model, a
    /// time-delay state's newest cell).
    fn cell_of(&self, node: CellId) -> CellId;

    /// Whether `input` has successors at `node`.
    fn is_admissible(&self, node: CellId, input: InputId) -> bool;

    /// Calls `f` with every successor of `(node, input)`, ascending; none when inadmissible.
    fn for_each_successor(&self, node: CellId, input: InputId, f: &mut dyn FnMut(CellId));

    /// The node of the nominal successor (the reach box's centre), if known.
    fn nominal_successor(&self, node: CellId, input: InputId) -> Option<CellId>;

    /// The nodes whose cell is in `cells` (a specification's cell set lifted onto the nodes).
    fn lift(&self, cells: &[bool]) -> NodeSet {
        NodeSet::from_fn(self.n_nodes(), |s| cells[self.cell_of(CellId(s as u32)).index()])
    }
}

impl dyn TransitionSystem + '_ {
    /// The admissible inputs of a node, ascending.
    pub fn admissible_inputs(&self, node: CellId) -> impl Iterator<Item = InputId> + '_ {
        (0..self.n_inputs() as u32).map(InputId).filter(move |u| self.is_admissible(node, *u))
    }

    /// The successors of `(node, input)`, ascending.
    pub fn successors(&self, node: CellId, input: InputId) -> Vec<CellId> {
        let mut out = Vec::new();
        self.for_each_successor(node, input, &mut |s| out.push(s));
        out
    }

    /// The largest of `value` over the successors of `(node, input)`: `None` if the input is
    /// inadmissible or a successor has no value (the worst case of SCOTS's Algorithm 2).
    pub fn worst_case(
        &self,
        node: CellId,
        input: InputId,
        value: impl Fn(usize) -> Option<u32>,
    ) -> Option<u32> {
        let (mut worst, mut any, mut all) = (0u32, false, true);
        self.for_each_successor(node, input, &mut |s| {
            any = true;
            match value(s.index()) {
                Some(v) => worst = worst.max(v),
                None => all = false,
            }
        });
        (any && all).then_some(worst)
    }

    /// The smallest of `value` over the successors of `(node, input)` that have one.
    pub fn best_case(
        &self,
        node: CellId,
        input: InputId,
        value: impl Fn(usize) -> Option<u32>,
    ) -> Option<u32> {
        let mut best: Option<u32> = None;
        self.for_each_successor(node, input, &mut |s| {
            if let Some(v) = value(s.index()) {
                best = Some(best.map_or(v, |b| b.min(v)));
            }
        });
        best
    }

    /// Whether every successor of `(node, input)` satisfies `member` (true when inadmissible).
    pub fn all_successors(&self, node: CellId, input: InputId, member: impl Fn(usize) -> bool) -> bool {
        let mut all = true;
        self.for_each_successor(node, input, &mut |s| all &= member(s.index()));
        all
    }
}

impl TransitionSystem for Abstraction {
    fn n_nodes(&self) -> usize {
        self.n_cells()
    }

    fn n_inputs(&self) -> usize {
        Abstraction::n_inputs(self)
    }

    fn cell_of(&self, node: CellId) -> CellId {
        node
    }

    fn is_admissible(&self, node: CellId, input: InputId) -> bool {
        Abstraction::is_admissible(self, node, input)
    }

    fn for_each_successor(&self, node: CellId, input: InputId, f: &mut dyn FnMut(CellId)) {
        self.post(node, input).iter().for_each(f);
    }

    fn nominal_successor(&self, node: CellId, input: InputId) -> Option<CellId> {
        Abstraction::nominal_successor(self, node, input)
    }

    fn lift(&self, cells: &[bool]) -> NodeSet {
        NodeSet::from_mask(cells)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_and_best_cases_read_the_successors() {
        let g = Abstraction::from_transitions(3, 2, &[(0, 0, vec![1, 2]), (1, 1, vec![1])]).expect("valid");
        let system: &dyn TransitionSystem = &g;
        let value = |c: usize| [None, Some(3), Some(5)][c];
        assert_eq!(system.worst_case(CellId(0), InputId(0), value), Some(5));
        assert_eq!(system.best_case(CellId(0), InputId(0), value), Some(3));
        assert_eq!(system.worst_case(CellId(0), InputId(1), value), None, "inadmissible");
        assert_eq!(system.worst_case(CellId(1), InputId(1), |_| None), None);
        assert_eq!(system.admissible_inputs(CellId(1)).collect::<Vec<_>>(), vec![InputId(1)]);
        assert_eq!(system.successors(CellId(0), InputId(0)), vec![CellId(1), CellId(2)]);
        assert!(system.all_successors(CellId(0), InputId(0), |c| c > 0));
        assert_eq!(system.lift(&[true, false, true]).to_mask(), vec![true, false, true]);
    }
}
