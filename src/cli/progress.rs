//! Progress bars on a terminal (indicatif): the command line's sink for the library's
//! `symbench::progress` tasks. Installed only when stderr is a terminal and the output is not
//! JSON or CSV, so logs and pipes stay clean.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::sync::Mutex;

use indicatif::{MultiProgress, ProgressBar, ProgressState, ProgressStyle};

/// One bar per running task.
struct Bars {
    multi: MultiProgress,
    bars: Mutex<HashMap<u64, ProgressBar>>,
}

/// The longest label shown; a longer one (a variant's name before its stage) keeps its end.
const LABEL_CHARS: usize = 44;

/// `label` cut to [`LABEL_CHARS`], keeping its start and its end (the variant and the stage).
fn fitted(label: &str) -> String {
    let chars: Vec<char> = label.chars().collect();
    if chars.len() <= LABEL_CHARS {
        return label.to_string();
    }
    let head: String = chars[..LABEL_CHARS / 2 - 1].iter().collect();
    let tail: String = chars[chars.len() - (LABEL_CHARS / 2 - 1)..].iter().collect();
    format!("{head}..{tail}")
}

/// A rate as people read it: `840/s`, `5.3k/s`, `1.2M/s`.
fn rate(per_sec: f64) -> String {
    match per_sec {
        r if !r.is_finite() => "-".to_string(),
        r if r < 10.0 => format!("{r:.1}/s"),
        r if r < 1e3 => format!("{r:.0}/s"),
        r if r < 1e6 => format!("{:.1}k/s", r / 1e3),
        r => format!("{:.1}M/s", r / 1e6),
    }
}

fn style(template: &str, fallback: ProgressStyle) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .map(|s| {
            s.with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(&rate(state.per_sec()));
            })
        })
        .unwrap_or(fallback)
}

impl symbench::progress::Sink for Bars {
    fn begin(&self, id: u64, label: &str, total: u64) {
        // `wide_bar` takes what the terminal's width leaves, so that a line never wraps.
        let bar = if total > 0 {
            let style = style("{msg} [{wide_bar}] {pos}/{len} {rate} {eta}", ProgressStyle::default_bar())
                .progress_chars("=> ");
            ProgressBar::new(total).with_style(style)
        } else {
            ProgressBar::new_spinner()
                .with_style(style("{spinner} {msg} {pos} {rate} {elapsed}", ProgressStyle::default_spinner()))
        };
        // Added to the multi-bar before it ticks, or it would draw on its own as well.
        let bar = self.multi.add(bar.with_message(fitted(label)));
        if total == 0 {
            // Work without a known total may advance rarely: the spinner and the time still move.
            bar.enable_steady_tick(std::time::Duration::from_millis(250));
        }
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
            // Off the multi-bar too, or its line stays drawn among the running ones.
            self.multi.remove(&bar);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_and_rates_read_at_a_glance() {
        assert_eq!(rate(5345.7644), "5.3k/s");
        assert_eq!(rate(12.4), "12/s");
        assert_eq!(rate(0.25), "0.2/s");
        assert_eq!(rate(2.5e6), "2.5M/s");
        assert_eq!(fitted("abstraction: cells"), "abstraction: cells");
        let long = "arm-log-fine[state.quantizer.eta=0.03,delays.alpha=0.1]: abstraction: cells";
        let cut = fitted(long);
        assert_eq!(cut.chars().count(), LABEL_CHARS);
        assert!(cut.starts_with("arm-log-fine[") && cut.ends_with("abstraction: cells"), "{cut}");
    }
}
