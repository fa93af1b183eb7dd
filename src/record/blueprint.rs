//! The viewer layout that travels with every recording. It names entity roots (`state_space`,
//! `arm`, `signals/...`, `events`, `legend`) and the `sim_time` timeline, and nothing of what is
//! drawn under them.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Tabs, TextDocumentView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// The recording's layout: the state space and the arm on the left; signals, events and the
/// legend on the right; the time panel on `sim_time`, opened at the end of the run.
pub fn blueprint() -> Blueprint {
    Blueprint::new(
        Horizontal::new([
            Vertical::new([
                Spatial2DView::new("State space (x1 rad →, x2 rad/s ↑)").with_origin("state_space").into(),
                Spatial2DView::new("Arm (m)").with_origin("arm").into(),
            ])
            .with_row_shares([3.0, 2.0])
            .into(),
            Vertical::new([
                TimeSeriesView::new("Angle and velocity").with_origin("signals/state").into(),
                TimeSeriesView::new("Inputs").with_origin("signals/input").into(),
                TimeSeriesView::new("Mode and steps-to-go").with_origin("signals/controller").into(),
                Tabs::new([
                    TextLogView::new("Events").with_origin("events").into(),
                    TextDocumentView::new("Legend").with_origin("legend").into(),
                ])
                .into(),
            ])
            .with_row_shares([2.0, 2.0, 2.0, 3.0])
            .into(),
        ])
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
