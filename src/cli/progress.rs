//! Progress bars on a terminal (indicatif): the command line's sink for the library's
//! `symbench::progress` tasks. Installed only when stderr is a terminal and the output is not
//! JSON or CSV, so logs and pipes stay clean.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::sync::Mutex;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// One bar per running task.
struct Bars {
    multi: MultiProgress,
    bars: Mutex<HashMap<u64, ProgressBar>>,
}

impl symbench::progress::Sink for Bars {
    fn begin(&self, id: u64, label: &str, total: u64) {
        let bar = if total > 0 {
            let style =
                ProgressStyle::with_template("{msg:48} [{bar:30}] {pos}/{len} ({per_sec}, {eta} left)")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> ");
            ProgressBar::new(total).with_style(style)
        } else {
            let style = ProgressStyle::with_template("{spinner} {msg:46} {pos} ({per_sec}, {elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_spinner());
            ProgressBar::new_spinner().with_style(style)
        };
        let bar = self.multi.add(bar.with_message(label.to_string()));
        if let Ok(mut bars) = self.bars.lock() {
            bars.insert(id, bar);
        }
    }

    fn advance(&self, id: u64, n: u64) {
        if let Ok(bars) = self.bars.lock()
            && let Some(bar) = bars.get(&id)
        {
            bar.inc(n);
        }
    }

    fn end(&self, id: u64) {
        if let Ok(mut bars) = self.bars.lock()
            && let Some(bar) = bars.remove(&id)
        {
            bar.finish_and_clear();
        }
    }
}

/// Installs the bars if stderr is a terminal and `machine_output` (JSON, CSV) is off.
pub fn install(machine_output: bool) {
    if !machine_output && std::io::stderr().is_terminal() {
        symbench::progress::install(Box::new(Bars {
            multi: MultiProgress::new(),
            bars: Mutex::new(HashMap::new()),
        }));
    }
}
