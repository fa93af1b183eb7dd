//! The finite input alphabet `U2` and its symbols. Knows nothing about cells or dynamics.

use crate::error::{Error, Result};
use crate::space::quantize::Axis;

/// An input symbol: an index into the [`InputSet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct InputId(pub u32);

impl InputId {
    /// The id as an index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// The finite input alphabet `U2`: the product of the levels of one quantizer axis per input
/// coordinate (the paper's `[U]_0.2 = 0.2Z ∩ U` is a uniform axis with `levels-in-x`).
#[derive(Debug, Clone, PartialEq)]
pub struct InputSet {
    dim: usize,
    values: Vec<f64>,
}

impl InputSet {
    /// The product of the axes' levels, first axis slowest.
    pub fn product(axes: &[Axis]) -> Result<Self> {
        if axes.is_empty() {
            return Err(Error::invalid("input", "needs at least one axis"));
        }
        let mut count: u128 = 1;
        for axis in axes {
            count = count.saturating_mul(axis.n_cells() as u128);
        }
        if count > u32::MAX as u128 {
            return Err(Error::TooLarge {
                what: "the input set (input ids are u32)".into(),
                count,
                limit: u32::MAX as u128,
            });
        }
        let mut values = Vec::with_capacity(count as usize * axes.len());
        let mut multi = vec![0usize; axes.len()];
        for _ in 0..count {
            values.extend(multi.iter().zip(axes).map(|(j, a)| a.levels()[*j]));
            for k in (0..axes.len()).rev() {
                multi[k] += 1;
                if multi[k] < axes[k].n_cells() {
                    break;
                }
                multi[k] = 0;
            }
        }
        Ok(InputSet { dim: axes.len(), values })
    }

    /// Input dimension m.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.values.len() / self.dim
    }

    /// The concrete input of a symbol.
    pub fn input(&self, id: InputId) -> &[f64] {
        &self.values[id.index() * self.dim..(id.index() + 1) * self.dim]
    }

    /// All input ids in order.
    pub fn input_ids(&self) -> impl Iterator<Item = InputId> + use<> {
        (0..self.n_inputs() as u32).map(InputId)
    }

    /// The input symbol whose value is nearest to `u` (infinity norm), if there is any input.
    pub fn nearest(&self, u: &[f64]) -> Option<InputId> {
        self.input_ids().min_by(|a, b| {
            let da = distance(self.input(*a), u);
            let db = distance(self.input(*b), u);
            da.total_cmp(&db)
        })
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}
