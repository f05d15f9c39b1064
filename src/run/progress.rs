//! The progress bar on stderr: simulated time, speed, time left, and how
//! far the steady-state test is.

use super::sampling::Steady;
use crate::io::format::{num, sig};
use std::fmt::Write as _;
use std::time::Instant;

/// The bar, when one is shown.
pub(super) struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    pub fn new(show: bool) -> Self {
        if !show {
            return Progress(None);
        }
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:20} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress(Some(b))
    }

    /// Show the run at simulated time t of `end`, after `steps` steps since
    /// `started`.
    pub fn update(&self, t: f64, end: f64, steps: u64, started: Instant, steady: Option<&Steady>) {
        if let Some(b) = &self.0 {
            b.set_position(((t / end).min(1.0) * 1000.0) as u64);
            let elapsed = started.elapsed().as_secs_f64();
            b.set_message(bar_message(t, end, steps, elapsed, steady));
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}

/// A wall-clock duration for the progress bar: `40 s`, `14 min`, `2.1 h`.
fn duration(s: f64) -> String {
    if !s.is_finite() {
        "?".into()
    } else if s < 90.0 {
        format!("{} s", s.ceil().max(1.0))
    } else if s < 5400.0 {
        format!("{} min", (s / 60.0).ceil())
    } else {
        format!("{} h", sig(s / 3600.0, 2))
    }
}

/// The progress bar's message: simulated time, speed, and the time left —
/// to the end time, at the mean speed so far; with a steady-state stop that
/// is an upper bound, and the bar says how far the steady test is.
fn bar_message(t: f64, end: f64, steps: u64, elapsed: f64, steady: Option<&Steady>) -> String {
    let rate = steps as f64 / elapsed.max(1e-9);
    let left = if t > 0.0 {
        (end - t).max(0.0) * elapsed / t
    } else {
        f64::INFINITY
    };
    let mut m = format!(
        "t = {} of {} s, {} steps/s | ",
        sig(t, 4),
        num(end),
        sig(rate, 3)
    );
    match steady {
        Some(st) => {
            let _ = write!(m, "≤ {} (end time); {}", duration(left), st.status(t));
        }
        None => {
            let _ = write!(m, "≈ {} (end time, no steady stop)", duration(left));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_says_what_stops_the_run_and_bounds_its_eta() {
        // 0.1 of 1 s simulated in 60 s: 9 min more to the end time.
        let none = bar_message(0.1, 1.0, 1000, 60.0, None);
        assert!(
            none.contains("≈ 9 min (end time, no steady stop)"),
            "{none}"
        );
        let mut st = Steady::new(1e-3, 0.2, 0.02, 1);
        let filling = bar_message(0.1, 1.0, 1000, 60.0, Some(&st));
        assert!(filling.contains("≤ 9 min (end time)"), "{filling}");
        assert!(
            filling.contains("steady test: 0.1 of 2 × 0.2 s windows"),
            "{filling}"
        );
        // A flow still rising 10% over the window: the change is shown.
        let mut t = 0.0;
        while st.last_change.is_none() {
            t += 0.02;
            st.sample(t, &[1.0 + t / 2.0]);
        }
        let msg = bar_message(t, 1.0, 1000, 60.0, Some(&st));
        // Means over (0, 0.2] and (0.2, 0.4] s: 1.055 and 1.155, 8.7% apart.
        assert!(msg.contains("ΔQ̄ 0.087 between 0.2 s windows"), "{msg}");
        assert!(msg.contains("stops below 0.001"), "{msg}");
    }
}
