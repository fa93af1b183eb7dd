//! The comparison of quantizers: cells and completion time of the paper's specification S per
//! choice of quantizer, from the tool's own runs on the ODE plant (`arm-log-fine`,
//! `arm-uniform-fine`, `arm-log-zoom`, and the paper's 25 cells with sound games and with the
//! plan), beside the paper's claims as reference rows (Section 6, THEORY.md 8.1): 25 states and
//! 11.8 s, and 33 refined against 49 uniform states for phi = 0.3, for which it gives no time.
//! One row per configuration, the cells on a logarithmic axis, the completion time on a linear
//! one; a run that does not complete S says why instead of a bar.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Written;
use super::canvas::{self, Backend, Drawn, Figure, bold, font, titled};
use super::runs::{RunData, Runs};
use crate::error::Result;
use crate::synthesis::controller::SynthesisKind;

/// The paper's completion time of S on its 25 states, s.
const PAPER_SECS: f64 = 11.8;
/// Bars of the paper's claims.
const CLAIM: RGBColor = RGBColor(160, 160, 160);
/// Bars of sound controllers.
const SOUND: RGBColor = RGBColor(35, 85, 200);
/// Bars of plans.
const PLAN: RGBColor = RGBColor(235, 140, 30);

/// Writes the comparison.
pub(super) fn write(out: &Path, runs: &Runs, files: &mut Vec<Written>) -> Result<()> {
    canvas::write(out, &Comparison::new(runs), files)
}

/// A row: a configuration, its cells and its completion time (or why there is none).
struct Row {
    name: String,
    detail: String,
    cells: usize,
    secs: Option<f64>,
    note: String,
    colour: RGBColor,
}

impl Row {
    fn claim(name: &str, detail: &str, cells: usize, secs: Option<f64>) -> Row {
        let note = if secs.is_some() { String::new() } else { "no time given".to_string() };
        Row { name: name.into(), detail: detail.into(), cells, secs, note, colour: CLAIM }
    }

    fn run(run: &RunData) -> Row {
        let (how, colour) = match run.kind {
            SynthesisKind::Sound => ("sound games", SOUND),
            SynthesisKind::Plan => ("plan, no guarantee", PLAN),
        };
        let secs = if run.trace.spec_met() { run.trace.completion_secs } else { None };
        Row {
            name: run.world.clone(),
            detail: format!("this tool, {how} · {}", run.quantizer),
            cells: run.partition.n_cells(),
            secs,
            note: if secs.is_some() { String::new() } else { run.outcome_words() },
            colour,
        }
    }
}

/// The comparison's rows, top to bottom.
struct Comparison {
    rows: Vec<Row>,
}

impl Comparison {
    fn new(runs: &Runs) -> Self {
        let rows = vec![
            Row::claim(
                "paper: T(Σ), τ = 0.2 s",
                "claim · logarithmic η = 0.2, a = 0.4",
                25,
                Some(PAPER_SECS),
            ),
            Row::claim("paper: T(Σ) refined", "claim for φ = 0.3 · + zoom Λδ = 0.3 in state 13", 33, None),
            Row::claim(
                "paper: uniform alternative",
                "claim for φ = 0.3 · uniform grid (Pola et al.)",
                49,
                None,
            ),
            Row::run(&runs.paper_plan),
            Row::run(&runs.paper_sound),
            Row::run(&runs.log_zoom),
            Row::run(&runs.uniform_fine),
            Row::run(&runs.log_fine),
        ];
        Comparison { rows }
    }

    /// Row `i`'s height on the charts' y axes (row 0 at the top).
    fn y(&self, i: usize) -> f64 {
        (self.rows.len() - 1 - i) as f64
    }
}

impl Figure for Comparison {
    fn figure(&self) -> &'static str {
        "comparison"
    }

    fn stem(&self) -> &'static str {
        "comparison-quantizers"
    }

    fn size(&self) -> (u32, u32) {
        (1700, 900)
    }

    /// The quantizer comparison (the paper's Section 6 claims against the tool's runs).
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let title = "Abstract states and completion time per quantizer: the paper's claims beside the tool's runs on the ODE plant";
        let lines = [
            "the tool's runs and the paper's first claim: S = S1, S1, S2, S1, S1 (φ = 0.48) from (−0.48, 0); the two claims marked φ = 0.3 are for the alternation S1, S2",
            "grey: the paper's claims (Section 6; dashed: its 11.8 s) · blue: the tool's sound games · orange: the tool's run of the paper's existential plan",
        ];
        let area = titled(root, title, &lines)?;
        let (labels, charts) = area.split_horizontally(560);
        let (cells, times) = charts.split_horizontally(520);
        let rows = self.rows.len() as f64;
        let mut chart = ChartBuilder::on(&cells)
            .caption("abstract states (cells)", font(17.0))
            .margin(14)
            .margin_right(30)
            .x_label_area_size(50)
            .build_cartesian_2d((10.0..10_000.0).log_scale(), -0.5..rows - 0.5)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("cells (logarithmic axis)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(font(14.0))
            .axis_desc_style(font(16.0))
            .draw()?;
        for (i, row) in self.rows.iter().enumerate() {
            let y = self.y(i);
            let bar = Rectangle::new([(10.0, y - 0.32), (row.cells as f64, y + 0.32)], row.colour.filled());
            chart.draw_series(std::iter::once(bar))?;
            let value = Text::new(
                row.cells.to_string(),
                (row.cells as f64 * 1.12, y),
                font(15.0).pos(Pos::new(HPos::Left, VPos::Center)),
            );
            chart.draw_series(std::iter::once(value))?;
            self.draw_label(root, &labels, chart.backend_coord(&(10.0, y)).1, row)?;
        }
        self.draw_times(&times)
    }
}

impl Comparison {
    /// A row's name (bold) and detail at pixel height `y` of the label column.
    fn draw_label<DB: Backend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        column: &DrawingArea<DB, Shift>,
        y: i32,
        row: &Row,
    ) -> Drawn {
        let (x, _) = column.get_base_pixel();
        let right = x + column.dim_in_pixel().0 as i32 - 6;
        root.draw_text(&row.name, &bold(16.0).pos(Pos::new(HPos::Right, VPos::Bottom)), (right, y))?;
        let detail = font(14.0).color(&RGBColor(70, 70, 70)).pos(Pos::new(HPos::Right, VPos::Top));
        root.draw_text(&row.detail, &detail, (right, y + 3))?;
        Ok(())
    }

    /// The completion times, with the paper's 11.8 s as a dashed line.
    fn draw_times<DB: Backend>(&self, area: &DrawingArea<DB, Shift>) -> Drawn {
        let rows = self.rows.len() as f64;
        let mut chart = ChartBuilder::on(area)
            .caption("completion time of S", font(17.0))
            .margin(14)
            .margin_right(30)
            .x_label_area_size(50)
            .build_cartesian_2d(0.0..16.0, -0.5..rows - 0.5)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("t (s)")
            .label_style(font(14.0))
            .axis_desc_style(font(16.0))
            .draw()?;
        let line = [(PAPER_SECS, -0.5), (PAPER_SECS, rows - 0.5)];
        chart.draw_series(DashedLineSeries::new(line, 6, 4, BLACK.mix(0.6).stroke_width(1)))?;
        for (i, row) in self.rows.iter().enumerate() {
            let y = self.y(i);
            let text = match row.secs {
                Some(secs) => {
                    let bar = Rectangle::new([(0.0, y - 0.32), (secs, y + 0.32)], row.colour.filled());
                    chart.draw_series(std::iter::once(bar))?;
                    (format!("{secs:.1} s"), secs + 0.3)
                }
                None => (row.note.clone(), 0.15),
            };
            let style = font(15.0).pos(Pos::new(HPos::Left, VPos::Center));
            chart.draw_series(std::iter::once(Text::new(text.0, (text.1, y), style)))?;
        }
        Ok(())
    }
}
