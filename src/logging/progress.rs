//! Progress display: an indicatif bar (position, rate, ETA, latest metric) on
//! a terminal; plain periodic lines when stdout is not a TTY (CI, nohup), so
//! logs never fill with bar redraws.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The bar on screen, if any: [`print_above`] prints above it.
static ACTIVE: Mutex<Option<(u64, ProgressBar)>> = Mutex::new(None);
static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// Print a line above the progress bar on screen (plainly when there is none),
/// so a run's notes (one per evaluation) and its bar do not overwrite each other.
pub fn print_above(text: &str) {
    match ACTIVE.lock().ok().and_then(|a| a.as_ref().map(|(_, b)| b.clone())) {
        Some(bar) => bar.println(text),
        None => println!("{text}"),
    }
}

/// A progress reporter over `total` units (`unit` names them: "frames", "episodes").
pub struct Progress {
    bar: Option<ProgressBar>,
    /// Its key in [`ACTIVE`].
    id: u64,
    label: String,
    unit: &'static str,
    total: u64,
    pos: u64,
    msg: String,
    start: Instant,
    last_line: Instant,
    every: Duration,
}

impl Progress {
    /// A bar on a TTY, periodic lines (every 10 s) otherwise.
    pub fn new(label: &str, total: u64, unit: &'static str) -> Self {
        let tty = std::io::stdout().is_terminal() && std::env::var_os("HAMMERLAB_PLAIN").is_none();
        let id = NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let bar = tty.then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stdout());
            let style = ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} {unit} {per_sec} ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("unit", move |_: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(unit);
            });
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            if let Ok(mut a) = ACTIVE.lock() {
                *a = Some((id, bar.clone()));
            }
            bar
        });
        let now = Instant::now();
        Progress {
            bar,
            id,
            label: label.to_string(),
            unit,
            total,
            pos: 0,
            msg: String::new(),
            start: now,
            last_line: now,
            every: Duration::from_secs(10),
        }
    }

    /// Set the interval of plain lines.
    pub fn with_interval(mut self, every: Duration) -> Self {
        self.every = every;
        self
    }

    /// Move to `pos`.
    pub fn set(&mut self, pos: u64) {
        self.pos = pos;
        match &self.bar {
            Some(bar) => bar.set_position(pos),
            None => {
                if self.last_line.elapsed() >= self.every {
                    self.last_line = Instant::now();
                    println!("{}", self.line());
                }
            }
        }
    }

    /// Set the trailing message (e.g. `eval success 0.84`).
    pub fn message(&mut self, msg: impl Into<String>) {
        self.msg = msg.into();
        if let Some(bar) = &self.bar {
            bar.set_message(self.msg.clone());
        }
    }

    /// Print a line above the bar (or plainly).
    pub fn println(&self, text: impl AsRef<str>) {
        match &self.bar {
            Some(bar) => bar.println(text.as_ref()),
            None => println!("{}", text.as_ref()),
        }
    }

    fn line(&self) -> String {
        let secs = self.start.elapsed().as_secs_f64().max(1e-9);
        let rate = self.pos as f64 / secs;
        let left = self.total.saturating_sub(self.pos);
        let eta = match (left, rate > 0.0) {
            (0, _) => "0s".to_string(),
            (_, true) => format!("{:.0}s", left as f64 / rate),
            (_, false) => "?".to_string(),
        };
        format!(
            "{}: {}/{} {} ({:.0}%) {:.1} {}/s elapsed {:.0}s eta {} {}",
            self.label,
            self.pos,
            self.total,
            self.unit,
            100.0 * self.pos as f64 / self.total.max(1) as f64,
            rate,
            self.unit,
            secs,
            eta,
            self.msg
        )
    }

    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Close the bar (or print a last line).
    pub fn finish(&self) {
        match &self.bar {
            Some(bar) => bar.finish(),
            None => println!("{}", self.line()),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Ok(mut a) = ACTIVE.lock() {
            if a.as_ref().is_some_and(|(id, _)| *id == self.id) {
                *a = None;
            }
        }
    }
}
