//! Translation invariance: when neither the vector field nor the growth bound depends on some
//! state coordinates (the vehicle's x and y), a solution translated along them is a solution, so
//! every cell that differs from another only in those coordinates has the same nominal
//! displacement `x(tau, s, u) - s` and, from the same initial radius, the same grown radius. The
//! build then integrates once per class and input instead of once per cell and input.
//!
//! Soundness: the class's initial radius is the largest over its cells (the widest cell of each
//! invariant axis), and the growth bound is monotone in it, so each cell's box `s + displacement
//! ± radius` contains the one its own integration would give up to floating-point rounding of the
//! sum `s + displacement` (a few ulps of `s`, far below the integration margin). The counts may
//! therefore differ from a per-cell build in rare boundary cases; `bench` reports both. With
//! validated integration the radius also holds the proven RK4 error (which holds for every
//! start in the domain, the representative's too) and those roundings, bounded by magnitude.

use rayon::prelude::*;

use crate::abstraction::inputs::InputId;
use crate::abstraction::overapprox::Overapproximation;
use crate::error::Result;
use crate::math::Rk4;
use crate::space::grid::CellId;

/// The classes of cells that differ only in the invariant coordinates, and the motion of each
/// class under each input.
#[derive(Debug, Clone)]
pub struct ClassMotions {
    dim: usize,
    n_inputs: usize,
    /// Per axis: whether it is invariant, its cell count, and its class stride (0 if invariant).
    invariant: Vec<bool>,
    axis_cells: Vec<usize>,
    class_strides: Vec<usize>,
    /// Per (class, input), `dim` displacements then `dim` radii (integration margin included).
    motion: Vec<f64>,
}

impl ClassMotions {
    /// Integrates the representative of every class (its invariant indices 0) under every input,
    /// in parallel. The partition must have no zoom refinement (checked by the world).
    pub fn new(over: &Overapproximation<'_>, invariant_coordinates: &[usize]) -> Result<Self> {
        let partition = over.partition();
        let dim = partition.dim();
        let n_inputs = over.inputs().n_inputs();
        let axis_cells: Vec<usize> = partition.axes().iter().map(|a| a.n_cells()).collect();
        let invariant: Vec<bool> = (0..dim).map(|i| invariant_coordinates.contains(&i)).collect();
        let mut class_strides = vec![0usize; dim];
        let mut n_classes = 1usize;
        for i in (0..dim).rev() {
            if !invariant[i] {
                class_strides[i] = n_classes;
                n_classes *= axis_cells[i];
            }
        }
        let mut classes =
            ClassMotions { dim, n_inputs, invariant, axis_cells, class_strides, motion: Vec::new() };
        let widest = classes.widest_initial_radius(over);
        let per_class: Vec<Vec<f64>> = (0..n_classes)
            .into_par_iter()
            .map_init(|| Rk4::new(dim), |rk4, class| classes.integrate_class(over, class, &widest, rk4))
            .collect::<Result<_>>()?;
        classes.motion = per_class.concat();
        Ok(classes)
    }

    /// Number of classes.
    pub fn n_classes(&self) -> usize {
        self.motion.len() / (2 * self.dim * self.n_inputs).max(1)
    }

    /// The class of a grid cell.
    pub fn class_of(&self, cell: CellId) -> usize {
        let mut rest = cell.index();
        let mut class = 0;
        for i in (0..self.dim).rev() {
            let j = rest % self.axis_cells[i];
            rest /= self.axis_cells[i];
            class += j * self.class_strides[i];
        }
        class
    }

    /// The displacement and the radius of a class under an input.
    pub fn motion(&self, class: usize, input: InputId) -> (&[f64], &[f64]) {
        let at = (class * self.n_inputs + input.index()) * 2 * self.dim;
        let m = &self.motion[at..at + 2 * self.dim];
        m.split_at(self.dim)
    }

    /// The cell of a class whose invariant indices are 0.
    fn representative(&self, class: usize) -> CellId {
        let (mut id, mut stride) = (0usize, 1usize);
        for i in (0..self.dim).rev() {
            if !self.invariant[i] {
                id += (class / self.class_strides[i]) % self.axis_cells[i] * stride;
            }
            stride *= self.axis_cells[i];
        }
        CellId(id as u32)
    }

    /// Per invariant axis, the largest initial deviation over its cells (0 on the others).
    fn widest_initial_radius(&self, over: &Overapproximation<'_>) -> Vec<f64> {
        let partition = over.partition();
        let mut widest = vec![0.0f64; self.dim];
        let mut stride = 1usize;
        for i in (0..self.dim).rev() {
            if self.invariant[i] {
                for j in 0..self.axis_cells[i] {
                    let cell = partition.cell(CellId((j * stride) as u32));
                    let r0 = over.initial_radius(&cell, &over.nominal_start(&cell));
                    widest[i] = widest[i].max(r0[i]);
                }
            }
            stride *= self.axis_cells[i];
        }
        widest
    }

    /// The motions of one class under every input, concatenated.
    fn integrate_class(
        &self,
        over: &Overapproximation<'_>,
        class: usize,
        widest: &[f64],
        rk4: &mut Rk4,
    ) -> Result<Vec<f64>> {
        let cell = over.partition().cell(self.representative(class));
        let start = over.nominal_start(&cell);
        let mut r0 = over.initial_radius(&cell, &start);
        for i in (0..self.dim).filter(|i| self.invariant[*i]) {
            r0[i] = widest[i];
        }
        let mut out = Vec::with_capacity(2 * self.dim * self.n_inputs);
        let domain = over.partition().domain();
        for input in over.inputs().input_ids() {
            let nominal = over.nominal_post(&start, input, rk4)?;
            let displacement: Vec<f64> = nominal.iter().zip(&start).map(|(x, s)| x - s).collect();
            let grown = over.grown_radius(&cell, input, &r0);
            if over.is_validated() {
                // The proven error, and the roundings of `x - s`, of a cell's `s + displacement`
                // and of its box's ends, which the magnitudes bound.
                let radius = (0..self.dim).map(|i| {
                    let span = domain.lo[i].abs().max(domain.hi[i].abs());
                    let magnitude = span + displacement[i].abs() + nominal[i].abs() + grown[i];
                    over.validated_radius(input, grown[i], i, magnitude)
                });
                out.extend_from_slice(&displacement);
                out.extend(radius);
                continue;
            }
            out.extend(displacement);
            let margin = over.params().integration_margin;
            out.extend(grown.iter().map(|r| r + margin));
        }
        Ok(out)
    }
}
