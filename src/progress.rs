//! Progress reporting: a bar on a terminal, plain periodic log lines otherwise.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use crate::ensemble::Progress;

/// Realizations done out of a known total, shown as a bar or as log lines every few seconds.
pub struct Reporter {
    bar: Option<ProgressBar>,
    total: u64,
    state: Mutex<(u64, Instant)>,
    started: Instant,
    label: String,
}

impl Reporter {
    pub fn new(label: &str, total: u64) -> Reporter {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} realizations, {per_sec}, eta {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_message(label.to_string());
            bar
        });
        Reporter {
            bar,
            total,
            state: Mutex::new((0, Instant::now())),
            started: Instant::now(),
            label: label.to_string(),
        }
    }

    pub fn set_label(&mut self, label: &str) {
        self.label = label.to_string();
        if let Some(bar) = &self.bar {
            bar.set_message(label.to_string());
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Progress for Reporter {
    fn realizations_done(&self, count: u64) {
        if let Some(bar) = &self.bar {
            bar.inc(count);
            return;
        }
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        state.0 += count;
        if state.1.elapsed() >= Duration::from_secs(10) || state.0 == self.total {
            state.1 = Instant::now();
            let secs = self.started.elapsed().as_secs_f64();
            eprintln!(
                "[ipva] {}: {}/{} realizations, {:.1}/s, {:.0} s elapsed",
                self.label,
                state.0,
                self.total,
                state.0 as f64 / secs.max(1e-9),
                secs
            );
        }
    }
}
