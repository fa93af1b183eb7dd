//! The successors of one (cell, input) pair as the store holds them: an explicit ascending list,
//! or, on a product grid without zoom refinement, the box of grid cells the reach box meets (its
//! lowest cell and its extent per axis). A box costs 4 + n bytes however many cells it holds;
//! SCOTS stores each successor (its lists cost about 7 bytes per transition on the vehicle).

use crate::space::grid::CellId;

/// The most axes a box-shaped post may have (the store falls back to lists above).
pub const MAX_BOX_DIM: usize = 8;

/// A box of grid cells: the flat index of its lowest cell and its extent (cell count) per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridBox<'a> {
    /// The grid index of the lowest cell.
    pub first: u32,
    /// Cells per axis, each at least 1.
    pub extents: &'a [u8],
    /// The grid's index step per axis (the last axis has stride 1).
    pub strides: &'a [u32],
    /// The grid's cell count per axis.
    pub shape: &'a [u32],
}

impl GridBox<'_> {
    /// The number of cells.
    pub fn len(&self) -> usize {
        self.extents.iter().map(|e| *e as usize).product()
    }

    /// Whether the box is empty (never, for a stored box).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the box holds the grid cell `id`.
    pub fn contains(&self, id: CellId) -> bool {
        (0..self.extents.len()).all(|i| {
            let index = |g: u32| (g / self.strides[i]) % self.shape[i];
            let (at, lo) = (index(id.0), index(self.first));
            at >= lo && at - lo < u32::from(self.extents[i])
        })
    }
}

/// The successors of a pair, ascending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Post<'a> {
    /// An explicit list.
    List(&'a [CellId]),
    /// A box of grid cells.
    Box(GridBox<'a>),
}

impl<'a> Post<'a> {
    /// No successor: the input is inadmissible.
    pub const EMPTY: Post<'static> = Post::List(&[]);

    /// The number of successors.
    pub fn len(&self) -> usize {
        match self {
            Post::List(cells) => cells.len(),
            Post::Box(b) => b.len(),
        }
    }

    /// Whether there is no successor.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether `id` is a successor.
    pub fn contains(&self, id: CellId) -> bool {
        match self {
            Post::List(cells) => cells.binary_search(&id).is_ok(),
            Post::Box(b) => b.contains(id),
        }
    }

    /// The successors in ascending order.
    pub fn iter(&self) -> PostIter<'a> {
        match *self {
            Post::List(cells) => PostIter::List(cells.iter()),
            Post::Box(b) => PostIter::Box { grid_box: b, offsets: [0; MAX_BOX_DIM], done: b.is_empty() },
        }
    }

    /// The successors as a vector.
    pub fn to_vec(&self) -> Vec<CellId> {
        self.iter().collect()
    }
}

impl<'a> IntoIterator for Post<'a> {
    type Item = CellId;
    type IntoIter = PostIter<'a>;
    fn into_iter(self) -> PostIter<'a> {
        self.iter()
    }
}

/// Iterates a [`Post`] in ascending order (a box: last axis fastest).
#[derive(Debug, Clone)]
pub enum PostIter<'a> {
    /// Over a list.
    List(std::slice::Iter<'a, CellId>),
    /// Over a box: the offset of the current cell per axis.
    Box {
        /// The box.
        grid_box: GridBox<'a>,
        /// The current cell's offset from the lowest one, per axis.
        offsets: [u8; MAX_BOX_DIM],
        /// Whether every cell was visited.
        done: bool,
    },
}

impl Iterator for PostIter<'_> {
    type Item = CellId;

    fn next(&mut self) -> Option<CellId> {
        match self {
            PostIter::List(it) => it.next().copied(),
            PostIter::Box { grid_box, offsets, done } => {
                if *done {
                    return None;
                }
                let dim = grid_box.extents.len();
                let id =
                    (0..dim).fold(grid_box.first, |id, i| id + u32::from(offsets[i]) * grid_box.strides[i]);
                let mut axis = dim;
                loop {
                    if axis == 0 {
                        *done = true;
                        break;
                    }
                    axis -= 1;
                    if offsets[axis] + 1 < grid_box.extents[axis] {
                        offsets[axis] += 1;
                        break;
                    }
                    offsets[axis] = 0;
                }
                Some(CellId(id))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 5 x 3 grid: strides 15, 3, 1.
    const STRIDES: [u32; 3] = [15, 3, 1];
    const SHAPE: [u32; 3] = [4, 5, 3];

    #[test]
    fn a_box_iterates_ascending_and_knows_its_cells() {
        let extents = [2u8, 2, 3];
        let post = Post::Box(GridBox { first: 3, extents: &extents, strides: &STRIDES, shape: &SHAPE });
        // (0..2) x (1..3) x (0..3) in (i, j, k) -> 15 i + 3 j + k.
        let expected: Vec<u32> = [3, 4, 5, 6, 7, 8, 18, 19, 20, 21, 22, 23].into();
        assert_eq!(post.iter().map(|c| c.0).collect::<Vec<_>>(), expected);
        assert_eq!(post.len(), 12);
        for g in 0..60 {
            assert_eq!(post.contains(CellId(g)), expected.contains(&g), "cell {g}");
        }
    }

    #[test]
    fn a_list_and_the_empty_post() {
        let cells = [CellId(1), CellId(4)];
        let post = Post::List(&cells);
        assert_eq!(post.to_vec(), cells.to_vec());
        assert!(post.contains(CellId(4)) && !post.contains(CellId(2)));
        assert!(Post::EMPTY.is_empty() && Post::EMPTY.iter().next().is_none());
    }
}
