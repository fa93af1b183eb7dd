//! The paper's figures (Ren & Dimarogonas, Section 6, Figs. 2–8) regenerated from the tool's own
//! output as static images, each as SVG and as PNG, plus one plot that compares quantizers. This
//! module is the only one that imports `plotters`.
//!
//! It owns the output folder (checked writable before any work), the list of figures and their
//! file names, and what `figures` reports: every file written, with its size. Each file is
//! written whole or not at all (`output::write_atomically`). The worlds are the shipped ones,
//! built in (`runs.rs`), so the command works from any directory. `runs.rs` computes what the
//! figures show (models, closed-loop runs) with the library's jobs and knows nothing of drawing;
//! `canvas.rs` renders a figure to both formats (`typeset.rs` sets the bitmap's text); `plane.rs` holds the state-plane drawing the
//! figures share, and `label.rs` places its labels where no arrow or trajectory crosses them; `model.rs` (Figs. 2 and 5), `trajectory.rs` (Figs. 3–4 and 6–7), `history.rs`
//! (Fig. 8) and `comparison.rs` (cells and completion times) each draw one kind of figure.

mod canvas;
mod comparison;
mod history;
mod label;
mod model;
mod plane;
mod runs;
mod trajectory;
mod typeset;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::{Value, json};

use crate::error::{Error, Result};

/// A file that `figures` wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Written {
    /// Which figure of the paper it regenerates, for example `Fig. 2`.
    pub figure: &'static str,
    /// The file.
    pub path: PathBuf,
    /// `svg` or `png`.
    pub format: &'static str,
    /// Its size in bytes.
    pub bytes: u64,
    /// The image's width in pixels (the SVG's width attribute).
    pub width: u32,
    /// The image's height in pixels.
    pub height: u32,
}

/// What `figures` did: the files, in the order written (by figure number, SVG before PNG), and
/// the time it took.
#[derive(Debug, Clone, PartialEq)]
pub struct FiguresReport {
    /// The output folder.
    pub out: PathBuf,
    /// Every file written.
    pub files: Vec<Written>,
    /// Wall time, s (runs, drawing and writing).
    pub secs: f64,
}

/// Fails before any work if `out` cannot hold the figures: creates it if missing and probes it
/// by creating and removing a file. The error names the folder.
pub fn check_out(out: &Path) -> Result<()> {
    let fail = |source: std::io::Error| Error::OutputFolder { folder: out.to_path_buf(), source };
    std::fs::create_dir_all(out).map_err(fail)?;
    if !out.is_dir() {
        return Err(fail(std::io::Error::new(std::io::ErrorKind::NotADirectory, "not a folder")));
    }
    let probe = crate::output::temporary_path(&out.join("figures-probe"));
    std::fs::OpenOptions::new().write(true).create_new(true).open(&probe).map_err(fail)?;
    std::fs::remove_file(&probe).map_err(fail)
}

/// Computes every figure from the shipped worlds and writes each as SVG and PNG into `out`:
/// `fig2-model`, `fig3-4-trajectory-input`, `fig5-zoom-model`, `fig6-7-zoom-trajectory-input`,
/// `fig8-zoom-history` and `comparison-quantizers`, in this order (by figure number).
pub fn write_all(out: &Path) -> Result<FiguresReport> {
    let start = Instant::now();
    check_out(out)?;
    canvas::register_fonts()?;
    let runs = runs::Runs::compute()?;
    // A stop request during the runs may have cut a closed loop short: draw nothing from it.
    let stop = || crate::interrupt::check("the figures");
    stop()?;
    // In figure-number order, which is the order `figures` lists them in.
    let mut files = Vec::new();
    model::write_paper(out, &runs, &mut files)?;
    stop()?;
    trajectory::write_paper(out, &runs, &mut files)?;
    stop()?;
    model::write_zoom(out, &runs, &mut files)?;
    stop()?;
    trajectory::write_zoom(out, &runs, &mut files)?;
    stop()?;
    history::write(out, &mut files)?;
    stop()?;
    comparison::write(out, &runs, &mut files)?;
    Ok(FiguresReport { out: out.to_path_buf(), files, secs: start.elapsed().as_secs_f64() })
}

/// `figures --json`: `{"out", "files": [{"figure", "path", "format", "bytes", "width",
/// "height"}], "total_bytes", "secs"}`.
pub fn json(report: &FiguresReport) -> Value {
    json!({
        "out": report.out,
        "files": report.files,
        "total_bytes": report.files.iter().map(|f| f.bytes).sum::<u64>(),
        "secs": report.secs,
    })
}
