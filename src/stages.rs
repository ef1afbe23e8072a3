//! Timing of init stages, with a progress line on a terminal (quiet otherwise).

use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::time::Instant;

/// Runs named stages, records their wall time (ms) and shows a spinner on a TTY.
pub struct Stages {
    pub times: BTreeMap<String, f64>,
    bar: ProgressBar,
}

impl Default for Stages {
    fn default() -> Self {
        Self::new()
    }
}

impl Stages {
    pub fn new() -> Self {
        let bar = if std::io::stderr().is_terminal() && std::env::var_os("CI").is_none() {
            let b = ProgressBar::new_spinner();
            b.set_style(ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}").unwrap());
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        } else {
            ProgressBar::hidden()
        };
        Stages {
            times: BTreeMap::new(),
            bar,
        }
    }

    /// Times `f` as stage `name`.
    pub fn run<T>(&mut self, name: &str, f: impl FnOnce() -> T) -> T {
        self.bar.set_message(name.to_string());
        let t = Instant::now();
        let out = f();
        *self.times.entry(name.to_string()).or_default() += t.elapsed().as_secs_f64() * 1e3;
        out
    }

    /// A progress bar over `len` items (hidden off a terminal).
    pub fn progress(&self, len: u64, msg: &str) -> ProgressBar {
        if self.bar.is_hidden() {
            return ProgressBar::hidden();
        }
        let b = ProgressBar::new(len);
        b.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} ({eta})").unwrap());
        b.set_message(msg.to_string());
        b
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
