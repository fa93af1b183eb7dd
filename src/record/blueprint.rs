//! The viewer layout that travels with every recording. It names entity roots (`state_space`,
//! `arm`, `signals/...`, `events`, `legend`) and the `sim_time` timeline, and nothing of what is
//! drawn under them.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView, TextDocumentView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// The recording's layout: the state space and the arm on the left; on the right the legend on
/// top, where the world, the outcome and the guarantee on the plant that ran are read when the
/// recording opens (behind a tab they went unseen, issue 28), then the signals, the pending
/// inputs when the controller's state has some (`pending_inputs`), and the events; the time
/// panel on `sim_time`, opened at the end of the run.
pub fn blueprint(pending_inputs: bool) -> Blueprint {
    Blueprint::new(
        Horizontal::new([
            Vertical::new([
                Spatial2DView::new("State space (x1 rad →, x2 rad/s ↑)").with_origin("state_space").into(),
                Spatial2DView::new("Arm (m)").with_origin("arm").into(),
            ])
            .with_row_shares([3.0, 1.0])
            .into(),
            right_column(pending_inputs),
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

/// The legend, the signals (with a view of the pending inputs in input units, apart from the
/// mode's axis, when there are some) and the events, top to bottom.
fn right_column(pending_inputs: bool) -> ContainerLike {
    let mut views: Vec<(ContainerLike, f32)> = vec![
        (TextDocumentView::new("Legend").with_origin("legend").into(), 3.0),
        (TimeSeriesView::new("Angle and velocity").with_origin("signals/state").into(), 2.0),
        (TimeSeriesView::new("Inputs (rad/s²)").with_origin("signals/input").into(), 2.0),
    ];
    if pending_inputs {
        let title = "Pending inputs (rad/s², sent, not yet applied)";
        views.push((TimeSeriesView::new(title).with_origin(super::delays::PENDING).into(), 1.5));
    }
    views.push((TimeSeriesView::new("Mode and steps-to-go").with_origin("signals/controller").into(), 2.0));
    views.push((TextLogView::new("Events").with_origin("events").into(), 2.0));
    let shares: Vec<f32> = views.iter().map(|(_, share)| *share).collect();
    Vertical::new(views.into_iter().map(|(view, _)| view)).with_row_shares(shares).into()
}
