//! Progress reporting: a bar on a terminal, plain periodic log lines otherwise.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use crate::ensemble::Progress;

/// A bar over `total` realizations when stderr is a terminal; `None` means plain log lines.
/// `scope` says what the total counts (e.g. "of 3 points"), so that a point counter in the
/// message is not read against the realization total. The rate is whole realizations a second.
fn terminal_bar(total: u64, scope: &str) -> Option<ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new(total);
        let template =
            format!("{{msg}} [{{bar:30}}] {{human_pos}}/{{human_len}} realizations{scope}, {{rate}}, eta {{eta}}");
        let style = ProgressStyle::with_template(&template)
            .map(|s| {
                s.with_key("rate", |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.0}/s", state.per_sec());
                })
            })
            .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar
    })
}

/// The part both reporters share: a bar on a terminal, else a log line at most every 10 s
/// (and at the end, for a known total).
struct BarOrLog {
    bar: Option<ProgressBar>,
    /// Realizations done, and when the last log line was written.
    state: Mutex<(u64, Instant)>,
    started: Instant,
}

impl BarOrLog {
    fn new(bar: Option<ProgressBar>) -> BarOrLog {
        BarOrLog { bar, state: Mutex::new((0, Instant::now())), started: Instant::now() }
    }

    /// `count` more realizations: the bar moves, or `log(done, seconds)` is written when it is
    /// time (`total`: also when it is reached).
    fn add(&self, count: u64, total: Option<u64>, log: impl FnOnce(u64, f64)) {
        if let Some(bar) = &self.bar {
            bar.inc(count);
            return;
        }
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        state.0 += count;
        if state.1.elapsed() >= Duration::from_secs(10) || Some(state.0) == total {
            state.1 = Instant::now();
            log(state.0, self.started.elapsed().as_secs_f64());
        }
    }

    /// A line above the bar, or in the log.
    fn println(&self, text: String) {
        match &self.bar {
            Some(bar) => bar.println(text),
            None => eprintln!("{text}"),
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Realizations done out of a known total, shown as a bar or as log lines every few seconds.
pub struct Reporter {
    out: BarOrLog,
    total: u64,
    label: String,
}

impl Reporter {
    pub fn new(label: &str, total: u64) -> Reporter {
        let bar = terminal_bar(total, "");
        if let Some(bar) = &bar {
            bar.set_message(label.to_string());
        }
        Reporter { out: BarOrLog::new(bar), total, label: label.to_string() }
    }

    pub fn set_label(&mut self, label: &str) {
        self.label = label.to_string();
        if let Some(bar) = &self.out.bar {
            bar.set_message(label.to_string());
        }
    }

    pub fn finish(&self) {
        self.out.finish();
    }
}

impl Progress for Reporter {
    fn realizations_done(&self, count: u64) {
        self.out.add(count, Some(self.total), |done, secs| {
            eprintln!(
                "[ipva] {}: {done}/{} realizations, {:.0}/s, {secs:.0} s elapsed",
                self.label,
                self.total,
                done as f64 / secs.max(1e-9)
            );
        });
    }
}

/// Progress of a run of many points: a bar over all realizations with the current point in
/// its message on a terminal, plain log lines otherwise (one per finished point, and one
/// every 10 s in between).
pub struct SweepReporter {
    out: BarOrLog,
    label: String,
    points: u64,
    realizations_per_point: u64,
    /// Points done, and realizations that sequential points did not need.
    state: Mutex<(u64, u64)>,
}

impl SweepReporter {
    /// `points` to compute, each with `realizations_per_point` realizations.
    pub fn new(label: &str, points: u64, realizations_per_point: u64) -> SweepReporter {
        let total = points * realizations_per_point;
        let scope = if points == 1 { String::new() } else { format!(" (all {points} points)") };
        let reporter = SweepReporter {
            out: BarOrLog::new(terminal_bar(total, &scope)),
            label: label.to_string(),
            points,
            realizations_per_point,
            state: Mutex::new((0, 0)),
        };
        reporter.set_message(0);
        reporter
    }

    fn set_message(&self, done: u64) {
        if let Some(bar) = &self.out.bar {
            bar.set_message(format!("{}: {done} of {} points done", self.label, self.points));
        }
    }

    /// A point finished; `line` says which and how it came out.
    pub fn point_done(&self, line: &str) {
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        state.0 += 1;
        self.set_message(state.0);
        // Above the bar on a terminal, so that the classes show there too.
        self.out.println(format!("[ipva] {}: point {}/{} {line}", self.label, state.0, self.points));
    }

    /// A sequential point stopped `count` realizations short of its cap: the bar moves on by
    /// them, and the estimate of what is left shrinks.
    pub fn realizations_skipped(&self, count: u64) {
        if let Some(bar) = &self.out.bar {
            bar.inc(count);
        }
        if let Ok(mut state) = self.state.lock() {
            state.1 += count;
        }
    }

    /// A line that should appear above the bar (or in the log).
    pub fn note(&self, line: &str) {
        self.out.println(format!("[ipva] {}: {line}", self.label));
    }

    pub fn finish(&self) {
        self.out.finish();
    }
}

impl Progress for SweepReporter {
    /// A sweep stops between chunks on SIGTERM or SIGINT ([`crate::cancel`]).
    fn cancelled(&self) -> bool {
        crate::cancel::requested()
    }

    fn realizations_done(&self, count: u64) {
        let (points_done, skipped) = self.state.lock().map_or((0, 0), |s| *s);
        self.out.add(count, None, |done, secs| {
            let total = (self.points * self.realizations_per_point).saturating_sub(skipped);
            let rate = done as f64 / secs.max(1e-9);
            // An upper bound for a sequential sweep: every point left may run to its cap.
            let left = total.saturating_sub(done) as f64 / rate.max(1e-9);
            eprintln!(
                "[ipva] {}: {points_done} of {} points done, {done}/{total} realizations, {rate:.0}/s, eta {left:.0} s",
                self.label, self.points
            );
        });
    }
}
