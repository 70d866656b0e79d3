//! The local launcher: each job is a child process of this same binary
//! (`hammerlab --config NAME OVERRIDES run_dir=JOBDIR`, `HAMMERLAB_PLAIN=1`),
//! at most `jobs` at a time, its stdout and stderr in `stdout.txt` and
//! `stderr.txt` of its run dir. The terminal shows one line per started job
//! (status, the latest line of its output): indicatif bars on a TTY, plain
//! lines otherwise. Ctrl-C (or SIGTERM) sends SIGINT to every running job,
//! waits for them to stop (SIGKILL after 10 s) and records them as interrupted.

use super::{Status, Sweep};
use crate::error::Interrupted;
use crate::logging;
use anyhow::{bail, Context, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::io::IsTerminal;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long stopped jobs get to exit after SIGINT before they are killed.
const GRACE: Duration = Duration::from_secs(10);

struct Running {
    index: usize,
    child: Child,
    started: Instant,
}

/// Jobs at a time: the sweep's `jobs`, else cores / threads per job.
pub fn parallelism(sweep: &Sweep) -> usize {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    sweep.launcher.jobs.unwrap_or(cores / sweep.launcher.threads_per_job.max(1)).max(1)
}

/// Run every job of `sweep` not marked done; `Err` if any failed or on Ctrl-C.
pub fn run(sweep: &mut Sweep, dir: &Path) -> Result<()> {
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let parallel = parallelism(sweep);
    let mut todo: VecDeque<usize> = VecDeque::new();
    for job in sweep.jobs.iter_mut().filter(|j| j.status != Status::Done) {
        job.status = Status::Pending;
        job.exit_code = None;
        todo.push_back(job.index);
    }
    sweep.save(dir)?;
    let mut view = View::new(sweep, parallel);
    if !todo.is_empty() {
        view.say(&format!("running {}, {parallel} at a time", crate::logging::count(todo.len(), "job")));
    }
    let mut running: Vec<Running> = Vec::new();
    while !(todo.is_empty() && running.is_empty()) {
        if logging::interrupted() {
            stop_all(sweep, dir, &mut running, &mut view)?;
            return Err(Interrupted.into());
        }
        // The next job starts when its threads fit beside the running ones'
        // (in order: a job that takes every core waits for the machine to empty).
        let budget = parallel * sweep.launcher.threads_per_job.max(1);
        loop {
            let Some(&next) = todo.front() else { break };
            let busy: usize = running.iter().map(|r| sweep.threads_of(&sweep.jobs[r.index])).sum();
            let need = sweep.threads_of(&sweep.jobs[next]).min(budget);
            if !running.is_empty() && busy + need > budget {
                break;
            }
            let Some(index) = todo.pop_front() else { break };
            match spawn(sweep, dir, index, &exe) {
                Ok(child) => {
                    sweep.jobs[index].status = Status::Running;
                    view.started(sweep, dir, index);
                    running.push(Running { index, child, started: Instant::now() });
                }
                Err(e) => {
                    sweep.jobs[index].status = Status::Failed;
                    view.ended(sweep, dir, index, &format!("failed to start: {}", crate::error::one_line(&e)));
                }
            }
            sweep.save(dir)?;
        }
        let mut k = 0;
        while k < running.len() {
            match running[k].child.try_wait().context("cannot wait for a job")? {
                Some(status) => {
                    let r = running.swap_remove(k);
                    let secs = r.started.elapsed().as_secs_f64();
                    let job = &mut sweep.jobs[r.index];
                    job.exit_code = Some(exit_code(status));
                    let done = status.success() && job.dir(dir).join("done").is_file();
                    job.wall_s = Some(job.wall_s.unwrap_or(0.0) + secs);
                    job.status = if done { Status::Done } else { Status::Failed };
                    let how = if done {
                        format!("done in {secs:.1} s")
                    } else {
                        format!("failed (exit {}) after {secs:.1} s; see {}/stderr.txt", exit_code(status), job.run_dir)
                    };
                    if done {
                        if let Some(e) = job.expected_s {
                            view.pace.0 += secs;
                            view.pace.1 += e;
                        }
                    }
                    view.ended(sweep, dir, r.index, &how);
                    sweep.save(dir)?;
                }
                None => k += 1,
            }
        }
        view.tick(sweep, dir, &running);
        std::thread::sleep(Duration::from_millis(100));
    }
    view.finish();
    let failed: Vec<String> =
        sweep.jobs.iter().filter(|j| j.status != Status::Done).map(|j| j.index.to_string()).collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} failed ({}); see {}",
            failed.len(),
            crate::logging::count(sweep.jobs.len(), "job"),
            failed.join(","),
            dir.display()
        );
    }
    println!("sweep: all {} done; results in {}", crate::logging::count(sweep.jobs.len(), "job"), dir.display());
    Ok(())
}

fn spawn(sweep: &Sweep, dir: &Path, index: usize, exe: &Path) -> Result<Child> {
    let job = &sweep.jobs[index];
    let run_dir = job.dir(dir);
    std::fs::create_dir_all(&run_dir).with_context(|| format!("cannot create {}", run_dir.display()))?;
    // Appended to: a re-run continues the job (resume=true) and its output.
    let open = |name: &str| {
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(run_dir.join(name))
            .with_context(|| format!("cannot open {name}"))
    };
    let (stdout, stderr) = (open("stdout.txt")?, open("stderr.txt")?);
    Command::new(exe)
        .arg("--config")
        .arg(sweep.config_of(job))
        .args(&job.overrides)
        .arg(format!("run_dir={}", run_dir.display()))
        .arg("resume=true")
        .current_dir(&sweep.cwd)
        .env("HAMMERLAB_PLAIN", "1")
        .env("HAMMERLAB_CFGS", &sweep.cfgs)
        .env("RAYON_NUM_THREADS", sweep.threads_of(job).to_string())
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        // Its own process group: a terminal's Ctrl-C reaches only the sweep,
        // which forwards it once (a second SIGINT would make a job exit at once).
        .process_group(0)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))
}

/// Exit code, or 128 + signal for a job killed by a signal.
fn exit_code(status: ExitStatus) -> i32 {
    status.code().unwrap_or_else(|| 128 + status.signal().unwrap_or(0))
}

/// SIGINT to every running job, wait (at most GRACE, then SIGKILL), record them.
fn stop_all(sweep: &mut Sweep, dir: &Path, running: &mut Vec<Running>, view: &mut View) -> Result<()> {
    view.say(&format!("interrupted: stopping {}", crate::logging::count(running.len(), "running job")));
    for r in running.iter() {
        // SAFETY: kill(2) on a child we spawned and have not reaped.
        unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGINT) };
    }
    let deadline = Instant::now() + GRACE;
    for mut r in running.drain(..) {
        let status = loop {
            if let Some(s) = r.child.try_wait()? {
                break s;
            }
            if Instant::now() >= deadline {
                let _ = r.child.kill();
                break r.child.wait()?;
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let job = &mut sweep.jobs[r.index];
        job.status = Status::Interrupted;
        job.exit_code = Some(exit_code(status));
        view.ended(sweep, dir, r.index, &format!("interrupted (exit {})", exit_code(status)));
    }
    view.finish();
    sweep.save(dir)
}

/// What the terminal shows: a bar per started job on a TTY, else plain lines
/// (on start and end of each job, and every 10 s the latest line of each
/// running one). A job is named by its index and its own overrides (those
/// that not every job shares; the shared ones are said once at the start);
/// each evaluation a job reports (a line of its output starting `eval `) is
/// printed above the bars as it comes.
struct View {
    mode: Mode,
    /// `[i] own overrides` per job.
    labels: Vec<String>,
    /// Bytes of each job's stdout.txt already scanned for evaluation lines;
    /// None for a job that did not start in this process (nothing to scan).
    seen: Vec<Option<u64>>,
    /// Seconds taken and expected by the jobs with an expected duration that
    /// finished in this process: their ratio corrects the other jobs' estimates.
    pace: (f64, f64),
    parallel: usize,
    started: Instant,
    /// The whole sweep's line (done / running / left, ETA): a bar on a TTY.
    total: Option<ProgressBar>,
}

/// `1h02m`, `12m05s`.
pub fn clock(s: f64) -> String {
    let s = s.round().max(0.0) as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, s % 3600 / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// `N done, N running, N left · elapsed · ETA` for the whole sweep: the ETA
/// adds up the expected durations of what is left ([`super::Job::expected_s`],
/// scaled by the pace of the jobs finished here) over `parallel` slots.
pub fn total_line(sweep: &Sweep, running: &[(usize, f64)], parallel: usize, pace: (f64, f64), elapsed: f64) -> String {
    let scale = if pace.1 > 0.0 { pace.0 / pace.1 } else { 1.0 };
    let running_ix: Vec<usize> = running.iter().map(|r| r.0).collect();
    let (mut done, mut left, mut work, mut longest) = (0, 0, 0.0f64, 0.0f64);
    let mut unknown = false;
    for job in &sweep.jobs {
        // A job on more threads than the launcher's fills that many slots for its time.
        let share = sweep.threads_of(job) as f64 / sweep.launcher.threads_per_job.max(1) as f64;
        if job.status == Status::Done {
            done += 1;
        } else if let Some(&(_, secs)) = running.iter().find(|r| r.0 == job.index) {
            let rest = job.expected_s.map_or(0.0, |e| (e * scale - secs).max(0.0));
            unknown |= job.expected_s.is_none();
            work += rest * share;
            longest = longest.max(rest);
        } else if !running_ix.contains(&job.index) {
            left += 1;
            unknown |= job.expected_s.is_none();
            work += job.expected_s.map_or(0.0, |e| e * scale) * share;
        }
    }
    let eta = (work / parallel.max(1) as f64).max(longest);
    let eta = if left + running.len() == 0 {
        String::new()
    } else if work == 0.0 && unknown {
        " · ETA unknown".to_string()
    } else {
        format!(" · ETA {}{}", clock(eta), if unknown { "+" } else { "" })
    };
    format!("{done} done, {} running, {left} left · {}{eta}", running.len(), clock(elapsed))
}

enum Mode {
    Bars { multi: MultiProgress, bars: Vec<Option<ProgressBar>>, last: Instant },
    Plain { last: Instant },
}

/// The overrides every job has, and each job's label without them.
fn labels(sweep: &Sweep) -> (Vec<String>, Vec<String>) {
    let shared: Vec<String> = match sweep.jobs.first() {
        Some(first) if sweep.jobs.len() > 1 => {
            first.overrides.iter().filter(|o| sweep.jobs.iter().all(|j| j.overrides.contains(o))).cloned().collect()
        }
        _ => Vec::new(),
    };
    let labels = sweep
        .jobs
        .iter()
        .map(|j| {
            let own: Vec<&str> = j.overrides.iter().filter(|o| !shared.contains(o)).map(String::as_str).collect();
            if own.is_empty() {
                format!("[{}]", j.index)
            } else {
                format!("[{}] {}", j.index, own.join(" "))
            }
        })
        .collect();
    (shared, labels)
}

impl View {
    fn new(sweep: &Sweep, parallel: usize) -> View {
        let n = sweep.jobs.len();
        let tty = std::io::stdout().is_terminal() && std::env::var_os("HAMMERLAB_PLAIN").is_none();
        let mut total = None;
        let mode = if tty {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stdout());
            if n > 1 {
                let style = ProgressStyle::with_template("{prefix:.bold} {wide_msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar());
                let bar = multi.add(ProgressBar::new_spinner().with_style(style));
                bar.set_prefix("all jobs:");
                total = Some(bar);
            }
            Mode::Bars { multi, bars: vec![None; n], last: Instant::now() }
        } else {
            Mode::Plain { last: Instant::now() }
        };
        let (shared, labels) = labels(sweep);
        let view =
            View { mode, labels, seen: vec![None; n], pace: (0.0, 0.0), parallel, started: Instant::now(), total };
        if !shared.is_empty() {
            view.say(&format!("every job: {}", shared.join(" ")));
        }
        view
    }

    fn label(&self, index: usize) -> &str {
        &self.labels[index]
    }

    fn say(&self, line: &str) {
        match &self.mode {
            Mode::Bars { multi, .. } => {
                let _ = multi.println(line);
            }
            Mode::Plain { .. } => println!("{line}"),
        }
    }

    fn started(&mut self, sweep: &Sweep, dir: &Path, index: usize) {
        // A re-run appends to stdout.txt: its earlier lines are not news.
        self.seen[index] =
            Some(std::fs::metadata(sweep.jobs[index].dir(dir).join("stdout.txt")).map_or(0, |m| m.len()));
        let label = self.labels[index].clone();
        match &mut self.mode {
            Mode::Bars { multi, bars, .. } => {
                let style = ProgressStyle::with_template("{prefix:.bold} [{elapsed_precise}] {wide_msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar());
                let bar = multi.add(ProgressBar::new_spinner().with_style(style));
                bar.set_prefix(label);
                bar.set_message("running");
                bars[index] = Some(bar);
            }
            Mode::Plain { .. } => println!("{label}: started"),
        }
    }

    fn ended(&mut self, sweep: &Sweep, dir: &Path, index: usize, how: &str) {
        self.news(sweep, dir, index);
        let label = self.labels[index].clone();
        match &mut self.mode {
            Mode::Bars { bars, multi, .. } => match &bars[index] {
                Some(bar) => bar.finish_with_message(how.to_string()),
                None => {
                    let _ = multi.println(format!("{label}: {how}"));
                }
            },
            Mode::Plain { .. } => println!("{label}: {how}"),
        }
    }

    /// Print the evaluation lines job `index` wrote since the last look (none
    /// for a job that did not start here: it would show an older run's lines).
    fn news(&mut self, sweep: &Sweep, dir: &Path, index: usize) {
        use std::io::{Read, Seek, SeekFrom};
        let Some(seen) = self.seen[index] else { return };
        let path = sweep.jobs[index].dir(dir).join("stdout.txt");
        let Ok(mut f) = std::fs::File::open(&path) else { return };
        let len = f.metadata().map_or(0, |m| m.len());
        if len <= seen || f.seek(SeekFrom::Start(seen)).is_err() {
            return;
        }
        let mut buf = Vec::new();
        if f.read_to_end(&mut buf).is_err() {
            return;
        }
        // Whole lines only: a line being written is read next time.
        let Some(end) = buf.iter().rposition(|&b| b == b'\n') else { return };
        self.seen[index] = Some(seen + end as u64 + 1);
        for line in String::from_utf8_lossy(&buf[..end]).lines().map(str::trim) {
            if line.starts_with("eval ") {
                self.say(&format!("{}: {line}", self.label(index)));
            }
        }
    }

    fn tick(&mut self, sweep: &Sweep, dir: &Path, running: &[Running]) {
        // The latest progress line (not an evaluation line, which is printed above).
        let latest = |r: &Running| {
            super::last_line_where(&sweep.jobs[r.index].dir(dir).join("stdout.txt"), |l| !l.starts_with("eval "))
        };
        let due = match &mut self.mode {
            Mode::Bars { last, .. } if last.elapsed() >= Duration::from_millis(500) => {
                *last = Instant::now();
                true
            }
            Mode::Plain { last } if last.elapsed() >= Duration::from_secs(10) => {
                *last = Instant::now();
                true
            }
            _ => false,
        };
        if !due {
            return;
        }
        for r in running {
            self.news(sweep, dir, r.index);
        }
        let times: Vec<(usize, f64)> = running.iter().map(|r| (r.index, r.started.elapsed().as_secs_f64())).collect();
        let total =
            total_line(sweep, &times, self.parallel, self.pace, self.started.elapsed().as_secs_f64());
        if let Some(bar) = &self.total {
            bar.set_message(total.clone());
        } else if sweep.jobs.len() > 1 {
            println!("all jobs: {total}");
        }
        match &self.mode {
            Mode::Bars { bars, .. } => {
                for r in running {
                    if let Some(bar) = &bars[r.index] {
                        bar.set_message(latest(r));
                    }
                }
            }
            Mode::Plain { .. } => {
                for r in running {
                    let secs = r.started.elapsed().as_secs();
                    println!("{}: running {secs} s | {}", self.label(r.index), latest(r));
                }
            }
        }
    }

    /// Leave finished bars on screen; stop redrawing.
    fn finish(&mut self) {
        if let Some(bar) = &self.total {
            bar.abandon();
        }
        if let Mode::Bars { bars, .. } = &self.mode {
            bars.iter().flatten().filter(|b| !b.is_finished()).for_each(ProgressBar::abandon);
        }
    }
}
