//! The one palette of the state-space view, with each colour's name in words, so that the legend
//! (`legend.rs`) states the colours the layers draw with and cannot drift from them (issue 28:
//! the shading ran green to yellow to blue while the legend said green to blue, and yellow was
//! both the current cell and a target).
//!
//! The roles are told apart by hue on the viewer's dark background: the winning domain is the
//! only blue, and its shading is the only thing that varies (lightness alone, so that it is
//! monotone); the targets are green, the current cell yellow, its reach box orange, the listed
//! successors magenta, the cells winning in no mode red, the time-delay model's knots violet,
//! the run white with the state in red; the partition is grey and the zoom cells teal, both thin
//! and faint, so that they frame the shading without covering it.

use rerun::Color;

/// A colour and its name in the legend.
#[derive(Clone, Copy)]
pub(super) struct Swatch {
    /// Red, green, blue.
    pub(super) rgb: (u8, u8, u8),
    /// Opacity, 255 opaque.
    pub(super) alpha: u8,
    /// The colour in words, as the legend says it.
    pub(super) name: &'static str,
}

impl Swatch {
    /// The colour as Rerun takes it.
    pub(super) fn color(self) -> Color {
        Color::from_unmultiplied_rgba(self.rgb.0, self.rgb.1, self.rgb.2, self.alpha)
    }
}

const fn swatch(rgb: (u8, u8, u8), alpha: u8, name: &'static str) -> Swatch {
    Swatch { rgb, alpha, name }
}

/// The grid cells' outlines: faint, so that the shading shows through a fine grid.
pub(super) const GRID: Swatch = swatch((130, 130, 150), 70, "faint grey");
/// The quantized measurements q of grid cells.
pub(super) const Q: Swatch = swatch((170, 170, 190), 200, "grey");
/// The zoom cells' outlines and q (eq. (13)).
pub(super) const ZOOM_CELL: Swatch = swatch((0, 190, 190), 90, "faint teal");
/// The outline of each refined logarithmic cell.
pub(super) const ZOOM_PARENT: Swatch = swatch((0, 225, 225), 150, "teal");
/// The state set X.
pub(super) const STATE_SET: Swatch = swatch((230, 230, 230), 255, "white");
/// The domain, the union of the cells.
pub(super) const DOMAIN: Swatch = swatch((110, 110, 130), 255, "grey");
/// The waypoint targets' outlines and labels.
pub(super) const TARGET: Swatch = swatch((60, 220, 90), 255, "green");
/// The cells winning in no mode.
pub(super) const NO_CONTROLLER: Swatch = swatch((200, 40, 40), 120, "dark red");
/// The current cell.
pub(super) const CURRENT_CELL: Swatch = swatch((255, 230, 0), 255, "yellow");
/// The reach box of the chosen input.
pub(super) const REACH_BOX: Swatch = swatch((255, 140, 0), 255, "orange");
/// The successors the abstraction lists.
pub(super) const SUCCESSORS: Swatch = swatch((255, 60, 255), 255, "magenta");
/// The time-delay model's older knots: their x2 ranges, the sampled states and the spline.
pub(super) const KNOTS: Swatch = swatch((190, 140, 255), 255, "violet");
/// The static transition graph's arrows (small abstractions only).
pub(super) const TRANSITIONS: Swatch = swatch((150, 150, 255), 60, "faint lavender");
/// The concrete path and the sampled states.
pub(super) const TRAJECTORY: Swatch = swatch((255, 255, 255), 255, "white");
/// The state at physics resolution.
pub(super) const STATE: Swatch = swatch((255, 50, 50), 255, "red");

/// The shading at 0 worst-case steps to go (the waypoint's own cells).
const SHADING_NEAR: (f64, f64, f64) = (175.0, 220.0, 255.0);
/// The shading at the mode's largest number of steps to go.
const SHADING_FAR: (f64, f64, f64) = (20.0, 45.0, 125.0);
/// The shading's opacity: light enough that the partition and the run show through.
const SHADING_ALPHA: u8 = 150;
/// The shading's scale in words.
pub(super) const SHADING_NAME: &str = "light blue (few worst-case steps to the waypoint) to dark blue (many)";

/// The winning domain's shading for `steps` of at most `max_steps` worst-case steps to go: one
/// hue, darker with more steps (linear in the steps, so the order of two cells is the order of
/// their shades).
pub(super) fn shading(steps: u32, max_steps: u32) -> Color {
    let t = if max_steps == 0 { 0.0 } else { f64::from(steps.min(max_steps)) / f64::from(max_steps) };
    let mix = |near: f64, far: f64| (near + (far - near) * t).round() as u8;
    Color::from_unmultiplied_rgba(
        mix(SHADING_NEAR.0, SHADING_FAR.0),
        mix(SHADING_NEAR.1, SHADING_FAR.1),
        mix(SHADING_NEAR.2, SHADING_FAR.2),
        SHADING_ALPHA,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shading is monotone: every channel moves one way from 0 steps to the largest.
    #[test]
    fn shading_darkens_monotonically() {
        let shades: Vec<[u8; 4]> = (0..=40).map(|v| shading(v, 40).to_array()).collect();
        for pair in shades.windows(2) {
            for channel in 0..3 {
                assert!(pair[1][channel] <= pair[0][channel], "{pair:?}");
            }
        }
        assert_eq!(shading(0, 0).to_array(), shades[0]);
    }
}
