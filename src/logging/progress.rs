//! Progress display: an indicatif bar (position, rate, ETA, latest metric) on
//! a terminal; plain periodic lines when stdout is not a TTY (CI, nohup), so
//! logs never fill with bar redraws.
//!
//! Rate and ETA are this process's own ([`estimate`]): the work done since the
//! first position it was given (a resumed run's restored frames are not
//! counted) over the wall time since then, evaluations included, so an
//! evaluation slows the estimate a little instead of spiking it (indicatif's
//! own `{per_sec}` and `{eta}` are short-window estimates).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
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
    /// The first position set and when: where this process's work starts.
    base: Arc<Mutex<Option<(u64, Instant)>>>,
    last_line: Instant,
    every: Duration,
}

impl Progress {
    /// A bar on a TTY, periodic lines (every 10 s) otherwise.
    pub fn new(label: &str, total: u64, unit: &'static str) -> Self {
        let tty = std::io::stdout().is_terminal() && std::env::var_os("HAMMERLAB_PLAIN").is_none();
        let id = NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let base: Arc<Mutex<Option<(u64, Instant)>>> = Arc::default();
        let bar = tty.then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stdout());
            let (b1, b2) = (base.clone(), base.clone());
            let style = ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} {unit} {rate} ETA {left} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("unit", move |_: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(unit);
            })
            .with_key("rate", move |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let e = estimate_at(&b1, s.pos(), total);
                let _ = write!(w, "{:.1}/s", e.rate);
            })
            .with_key("left", move |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(&short_duration(estimate_at(&b2, s.pos(), total).eta));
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
            base,
            last_line: now,
            every: Duration::from_secs(10),
        }
    }

    /// Set the interval of plain lines.
    pub fn with_interval(mut self, every: Duration) -> Self {
        self.every = every;
        self
    }

    /// Move to `pos`. The first call fixes where this process's work starts
    /// (a resumed run's restored position).
    pub fn set(&mut self, pos: u64) {
        self.pos = pos;
        if let Ok(mut b) = self.base.lock() {
            b.get_or_insert((pos, Instant::now()));
        }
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
        let secs = self.start.elapsed().as_secs_f64();
        let e = estimate_at(&self.base, self.pos, self.total);
        let (rate, eta) = (e.rate, e.eta.map_or("?".to_string(), |s| format!("{s:.0}s")));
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

    /// Close the bar (or print a last line), at the total: the work is done.
    pub fn finish(&mut self) {
        self.pos = self.total;
        match &self.bar {
            Some(bar) => {
                bar.set_position(self.total);
                bar.finish()
            }
            None => println!("{}", self.line()),
        }
    }
}

/// Throughput and time left of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Units per second.
    pub rate: f64,
    /// Seconds left; `None` until some work was done.
    pub eta: Option<f64>,
}

/// The rate and ETA at position `now` of `total`, `elapsed` seconds after the
/// process was at position `start` (the first position it was given: a
/// resumed run's restored work is not its own). The wall time includes every
/// evaluation, so the ETA assumes they go on at the same share.
pub fn estimate(start: u64, now: u64, elapsed: f64, total: u64) -> Estimate {
    let done = now.saturating_sub(start) as f64;
    let rate = if elapsed > 0.0 { done / elapsed } else { 0.0 };
    let left = total.saturating_sub(now) as f64;
    let eta = if left == 0.0 {
        Some(0.0)
    } else if rate > 0.0 {
        Some(left / rate)
    } else {
        None
    };
    Estimate { rate, eta }
}

/// [`estimate`] from a bar's first position and time (none yet: no rate).
fn estimate_at(base: &Mutex<Option<(u64, Instant)>>, now: u64, total: u64) -> Estimate {
    match base.lock().ok().and_then(|b| *b) {
        Some((start, t0)) => estimate(start, now, t0.elapsed().as_secs_f64(), total),
        None => estimate(now, now, 0.0, total),
    }
}

/// Seconds as the bar shows them: `45s`, `12m05s`, `3h07m`, `?` for none.
pub fn short_duration(secs: Option<f64>) -> String {
    let Some(s) = secs else { return "?".into() };
    let s = s.round() as u64;
    match s {
        0..=59 => format!("{s}s"),
        60..=3599 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, s / 60 % 60),
    }
}

#[cfg(test)]
mod tests {
    use super::{estimate, short_duration};

    #[test]
    fn rate_and_eta_count_only_this_processs_work() {
        // A fresh run: 300 of 1000 frames in 3 s.
        let e = estimate(0, 300, 3.0, 1000);
        assert_eq!(e.rate, 100.0);
        assert_eq!(e.eta, Some(7.0));
        // Resumed at 600: 200 more frames in 2 s is 100/s, not 800/2.
        let e = estimate(600, 800, 2.0, 1000);
        assert_eq!(e.rate, 100.0);
        assert_eq!(e.eta, Some(2.0));
        // Nothing done yet: no rate, no ETA (not 0 s, not infinity).
        assert_eq!(estimate(600, 600, 5.0, 1000).eta, None);
        assert_eq!(estimate(0, 0, 0.0, 1000).rate, 0.0);
        // Done: 0 s left.
        assert_eq!(estimate(0, 1000, 4.0, 1000).eta, Some(0.0));
        assert_eq!(estimate(0, 1200, 4.0, 1000).eta, Some(0.0));
    }

    #[test]
    fn an_evaluation_slows_the_estimate_without_spiking_it() {
        // 10 s of training at 100/s, then a 10 s evaluation: the rate over
        // the whole wall time halves, the ETA doubles; it never goes to hours.
        let before = estimate(0, 1000, 10.0, 10_000);
        let after = estimate(0, 1000, 20.0, 10_000);
        assert_eq!(before.eta, Some(90.0));
        assert_eq!(after.eta, Some(180.0));
    }

    #[test]
    fn durations() {
        assert_eq!(short_duration(None), "?");
        assert_eq!(short_duration(Some(45.2)), "45s");
        assert_eq!(short_duration(Some(725.0)), "12m05s");
        assert_eq!(short_duration(Some(3600.0 * 3.0 + 7.0 * 60.0)), "3h07m");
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
