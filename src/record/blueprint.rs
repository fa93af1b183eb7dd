//! The viewer layout that travels with every recording. It names entity roots (`state_space`,
//! `arm`, `signals/...`, `events`, `legend`) and the `sim_time` timeline, and nothing of what is
//! drawn under them.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView, TextDocumentView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// The titles and the views a recording's layout has.
#[derive(Debug, Clone, PartialEq)]
pub struct Views {
    /// The state plane's title, with its axes.
    pub state_plane: String,
    /// The state signals' title.
    pub state_signals: String,
    /// The input signals' title.
    pub input_signals: String,
    /// Whether the controller's state has pending inputs (a view of their own).
    pub pending_inputs: bool,
    /// Whether the arm is drawn (below the state plane).
    pub arm: bool,
}

impl Views {
    /// The arm's views and titles (x1 the angle, x2 the angular velocity, u in rad/s²).
    pub fn arm(pending_inputs: bool) -> Views {
        Views {
            state_plane: "State space (x1 rad →, x2 rad/s ↑)".into(),
            state_signals: "Angle and velocity".into(),
            input_signals: "Inputs (rad/s²)".into(),
            pending_inputs,
            arm: true,
        }
    }
}

/// The recording's layout: the state space and (for the arm) the arm on the left; on the right
/// the legend on top, where the world, the outcome and the guarantee on the plant that ran are
/// read when the recording opens (behind a tab they went unseen, issue 28), then the signals, the
/// pending inputs when the controller's state has some, and the events; the time panel on
/// `sim_time`, opened at the end of the run.
pub fn blueprint(views: &Views) -> Blueprint {
    let mut left: Vec<ContainerLike> =
        vec![Spatial2DView::new(views.state_plane.as_str()).with_origin("state_space").into()];
    if views.arm {
        left.push(Spatial2DView::new("Arm (m)").with_origin("arm").into());
    }
    let shares = if views.arm { vec![3.0, 1.0] } else { vec![1.0] };
    Blueprint::new(
        Horizontal::new([Vertical::new(left).with_row_shares(shares).into(), right_column(views)])
            .with_column_shares([3.0, 2.0]),
    )
    .with_time_panel(
        TimePanel::new()
            .with_timeline("sim_time")
            .with_play_state(PlayState::Following)
            .with_state(PanelState::Collapsed),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
}

/// The legend, the signals, the pending inputs (if any), the mode and the events.
fn right_column(views: &Views) -> ContainerLike {
    let mut shown: Vec<(ContainerLike, f32)> = vec![
        (TextDocumentView::new("Legend").with_origin("legend").into(), 3.0),
        (TimeSeriesView::new(views.state_signals.as_str()).with_origin("signals/state").into(), 2.0),
        (TimeSeriesView::new(views.input_signals.as_str()).with_origin("signals/input").into(), 2.0),
    ];
    if views.pending_inputs {
        let title = if views.arm {
            "Pending inputs (rad/s², sent, not yet applied)"
        } else {
            "Pending inputs (sent, not yet applied)"
        };
        shown.push((TimeSeriesView::new(title).with_origin(super::delays::PENDING).into(), 1.5));
    }
    shown.push((TimeSeriesView::new("Mode and steps-to-go").with_origin("signals/controller").into(), 2.0));
    shown.push((TextLogView::new("Events").with_origin("events").into(), 2.0));
    let shares: Vec<f32> = shown.iter().map(|(_, share)| *share).collect();
    Vertical::new(shown.into_iter().map(|(view, _)| view)).with_row_shares(shares).into()
}
