//! Specifications over continuous regions, rounded onto the partition in one place, as in SCOTS
//! and Dionysos: targets and safe sets inward (the cells inside the region), obstacles outward
//! (the cells meeting it). The result is plain cell sets; synthesis never sees a continuous region.

use crate::error::{Error, Result};
use crate::math::BoxN;
use crate::space::grid::Partition;

/// A set of cells as a membership vector indexed by cell id.
pub type CellMask = Vec<bool>;

/// The cells whose closed box lies inside the closed region (inward rounding). One cell is
/// reused for all: a fresh cell and box for each of DC-DC's 639,200 cells cost about 0.1 s.
pub fn cells_inside(partition: &Partition, region: &BoxN) -> CellMask {
    let Some(first) = partition.cell_ids().next() else { return Vec::new() };
    let mut cell = partition.cell(first);
    partition
        .cell_ids()
        .map(|id| {
            partition.cell_into(id, &mut cell);
            region.contains_bounds(&cell.lo, &cell.hi)
        })
        .collect()
}

/// The cells whose closed box meets the closed region (outward rounding).
pub fn cells_meeting(partition: &Partition, region: &BoxN) -> CellMask {
    let mut mask = vec![false; partition.n_cells()];
    if let Some(range) = partition.cells_meeting(region) {
        partition.for_each_in_range(&range, |id| mask[id.index()] = true);
    }
    mask
}

/// Number of members of a mask.
pub fn count(mask: &[bool]) -> usize {
    mask.iter().filter(|m| **m).count()
}

/// What the controller must achieve, over continuous regions.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// Stay in the safe set forever (maximal fixed point, SCOTS Algorithm 1).
    Safety,
    /// Visit the targets in order while staying safe and avoiding obstacles (one target is plain
    /// reach-avoid); with `repeat`, cycle through them forever.
    Sequence {
        /// The waypoint regions, in order.
        targets: Vec<NamedRegion>,
        /// Whether the sequence repeats forever.
        repeat: bool,
    },
}

/// A region with a label for reports.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedRegion {
    /// A label, such as `(-phi,0)`.
    pub label: String,
    /// The closed box.
    pub region: BoxN,
}

/// A specification: a goal, a safe set and obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The goal.
    pub goal: Goal,
    /// The safe set (the state set X unless given).
    pub safe: BoxN,
    /// Regions to avoid.
    pub obstacles: Vec<BoxN>,
}

/// A specification rounded onto the partition.
#[derive(Debug, Clone, PartialEq)]
pub struct AbstractSpec {
    /// Cells that must never be entered: outside the safe set (inward) or meeting an obstacle
    /// (outward).
    pub avoid: CellMask,
    /// Target cells of each waypoint (inside the waypoint region and not avoided); empty for safety.
    pub targets: Vec<CellMask>,
    /// Labels of the waypoints.
    pub labels: Vec<String>,
    /// Whether the sequence repeats.
    pub repeat: bool,
    /// Whether the goal is safety.
    pub safety: bool,
}

impl AbstractSpec {
    /// The same specification on the states of a model whose states stand for cells (the
    /// time-delay model: a state is avoided, or a target, when its newest cell is): every mask
    /// goes through `lift`.
    pub fn lifted(&self, lift: impl Fn(&[bool]) -> CellMask) -> AbstractSpec {
        AbstractSpec {
            avoid: lift(&self.avoid),
            targets: self.targets.iter().map(|t| lift(t)).collect(),
            labels: self.labels.clone(),
            repeat: self.repeat,
            safety: self.safety,
        }
    }
}

impl Spec {
    /// Rounds the specification onto the partition. Fails, naming the waypoint, if a target has no
    /// cell after inward rounding.
    pub fn round(&self, partition: &Partition) -> Result<AbstractSpec> {
        let safe = cells_inside(partition, &self.safe);
        if count(&safe) == 0 {
            return Err(Error::invalid(
                "safe",
                format!(
                    "the safe set [{:?}, {:?}] contains no whole cell of the partition after inward rounding",
                    self.safe.lo, self.safe.hi
                ),
            ));
        }
        let mut avoid: CellMask = safe.iter().map(|s| !s).collect();
        for obstacle in &self.obstacles {
            for (a, m) in avoid.iter_mut().zip(cells_meeting(partition, obstacle)) {
                *a |= m;
            }
        }
        let (targets, labels, repeat, safety) = match &self.goal {
            Goal::Safety => (Vec::new(), Vec::new(), false, true),
            Goal::Sequence { targets, repeat } => {
                let mut masks = Vec::with_capacity(targets.len());
                for (i, t) in targets.iter().enumerate() {
                    let mut mask = cells_inside(partition, &t.region);
                    for (m, a) in mask.iter_mut().zip(&avoid) {
                        *m &= !a;
                    }
                    if count(&mask) == 0 {
                        return Err(Error::invalid(
                            format!("targets[{i}]"),
                            format!(
                                "waypoint {} = [{:?}, {:?}] contains no whole safe cell of the partition after inward rounding; refine the grid or enlarge the region",
                                t.label, t.region.lo, t.region.hi
                            ),
                        ));
                    }
                    masks.push(mask);
                }
                (masks, targets.iter().map(|t| t.label.clone()).collect(), *repeat, false)
            }
        };
        Ok(AbstractSpec { avoid, targets, labels, repeat, safety })
    }
}

/// The paper's specification S = S1, S1, S2, S1, S1 (Section 6) from (-phi, 0), written as the
/// ordered waypoints it implies: S1 visits (0,0) then (-phi,0); S2 visits (0,phi), (phi,0),
/// (0,-phi), (-phi,0). Each waypoint is the closed region of the coarse quantizer cell containing
/// it (`region_of` maps a point to that box), so a fine grid's targets are the fine cells inside
/// the paper's coarse cells.
pub fn paper_waypoints(
    phi: f64,
    pattern: &[PaperMotion],
    mut region_of: impl FnMut(&[f64]) -> BoxN,
) -> Vec<NamedRegion> {
    let mut waypoints = Vec::new();
    let mut push =
        |label: &str, p: [f64; 2]| waypoints.push(NamedRegion { label: label.into(), region: region_of(&p) });
    for motion in pattern {
        match motion {
            PaperMotion::S1 => {
                push("(0,0)", [0.0, 0.0]);
                push("(-phi,0)", [-phi, 0.0]);
            }
            PaperMotion::S2 => {
                push("(0,phi)", [0.0, phi]);
                push("(phi,0)", [phi, 0.0]);
                push("(0,-phi)", [0.0, -phi]);
                push("(-phi,0)", [-phi, 0.0]);
            }
        }
    }
    waypoints
}

/// The periodic motions of the paper's example.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperMotion {
    /// (-phi,0) ↔ (0,0).
    S1,
    /// (-phi,0) → (0,phi) → (phi,0) → (0,-phi) → (-phi,0).
    S2,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::quantize::{CellSet, Logarithmic, Quantizer};

    fn paper() -> Partition {
        let q = Quantizer::Logarithmic(Logarithmic::from_eta_a(0.2, 0.4).expect("valid"));
        let axis = q.axis(-1.0, 1.0, CellSet::LevelsInX).expect("axis");
        Partition::new(vec![axis.clone(), axis]).expect("partition")
    }

    #[test]
    fn rounding_is_inward_for_targets_and_outward_for_obstacles() {
        let p = paper();
        let region = BoxN::new(vec![-0.6, -0.4], vec![-0.4, 0.4]);
        let inside = cells_inside(&p, &region);
        assert_eq!(count(&inside), 1);
        assert!(inside[7]); // q = (-0.48, 0)
        let slightly_smaller = BoxN::new(vec![-0.6, -0.4], vec![-0.4, 0.3999]);
        assert_eq!(count(&cells_inside(&p, &slightly_smaller)), 0);
        let meeting = cells_meeting(&p, &slightly_smaller);
        // Closed cells: x1 touches cells 0..=2, x2 touches cells 1..=2.
        assert_eq!(count(&meeting), 6);
    }

    #[test]
    fn paper_pattern_has_twelve_legs() {
        use PaperMotion::*;
        let w = paper_waypoints(0.48, &[S1, S1, S2, S1, S1], |p| BoxN::new(p.to_vec(), p.to_vec()));
        assert_eq!(w.len(), 12);
        assert_eq!(w[0].label, "(0,0)");
        assert_eq!(w[4].label, "(0,phi)");
        assert_eq!(w[11].label, "(-phi,0)");
    }

    #[test]
    fn empty_target_names_the_waypoint() {
        let p = paper();
        let spec = Spec {
            goal: Goal::Sequence {
                targets: vec![NamedRegion {
                    label: "tiny".into(),
                    region: BoxN::new(vec![0.0, 0.0], vec![0.01, 0.01]),
                }],
                repeat: false,
            },
            safe: p.domain(),
            obstacles: vec![],
        };
        let err = spec.round(&p).expect_err("empty").to_string();
        assert!(err.contains("targets[0]") && err.contains("tiny"), "{err}");
    }
}
