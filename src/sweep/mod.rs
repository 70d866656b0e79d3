//! Sweeps (Hydra's multirun): `hammerlab --config NAME -m a=1,2 b=range(0,3)`
//! runs one job per point of the grid, each an ordinary run of this binary in
//! its own run directory under one sweep directory:
//!
//! ```text
//! results/<config>/multirun/<YYYYmmdd-HHMMSS>/
//!   sweep.yaml                   the jobs (index, overrides, run_dir) and their status
//!   0_a=1,b=0/                   job 0's run dir: config.yaml, CSVs, stdout.txt, stderr.txt, done
//!   1_a=1,b=1/ ...
//!   slurm/                       (SLURM launcher) array.sh and SLURM's own output
//! ```
//!
//! Every job's config is composed and validated before anything starts, so a
//! typo fails at once (exit 2). A finished job leaves `done` in its run dir;
//! `hammerlab sweep run DIR` (or the same command with `run_dir=DIR`) runs
//! what is not done yet. Launchers: [`local`] (child processes, default) and
//! [`slurm`] (one `sbatch --array` job).

pub mod expand;
pub mod local;
pub mod slurm;

use crate::config::{self, ConfigError};
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Sweep-level options of `hammerlab --config NAME -m ...` (they are not
/// config keys: they say how to run the jobs, not what the jobs are).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SweepArgs {
    /// Multirun: expand `key=a,b,c` and `key=range(start,stop[,step])` into the
    /// cartesian product and run one job per combination.
    #[arg(long, short = 'm')]
    pub multirun: bool,
    /// Where the jobs run: `local` (child processes) or `slurm` (an sbatch array).
    #[arg(long, value_enum, requires = "multirun", help_heading = "Sweep")]
    pub launcher: Option<LauncherKind>,
    /// Jobs at a time (local: default cores / threads-per-job; slurm: the array's `%N` throttle).
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub jobs: Option<usize>,
    /// Threads per job: sets RAYON_NUM_THREADS (candle's threads) in each job; default 1.
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub threads_per_job: Option<usize>,
    /// SLURM partition (sbatch --partition).
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub slurm_partition: Option<String>,
    /// SLURM time limit per job, e.g. `2:00:00` (sbatch --time).
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub slurm_time: Option<String>,
    /// CPUs per job (sbatch --cpus-per-task); default threads-per-job.
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub slurm_cpus_per_task: Option<usize>,
    /// Memory per job, e.g. `4G` (sbatch --mem).
    #[arg(long, requires = "multirun", help_heading = "Sweep")]
    pub slurm_mem: Option<String>,
    /// Any other sbatch option, e.g. `--sbatch-arg=--account=cs224r` (repeatable).
    #[arg(long, requires = "multirun", allow_hyphen_values = true, help_heading = "Sweep")]
    pub sbatch_arg: Vec<String>,
}

/// `hammerlab sweep ...`
#[derive(clap::Subcommand, Debug)]
pub enum SweepCommand {
    /// Run what is not done yet in an existing sweep directory, with the
    /// launcher it was started with (finished jobs are skipped).
    Run {
        dir: PathBuf,
        /// Jobs at a time (overrides the sweep's setting).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Print each job's status (SLURM: from squeue/sacct and the jobs' markers)
    /// and record it in sweep.yaml.
    Status { dir: PathBuf },
}

#[derive(clap::ValueEnum, Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum LauncherKind {
    #[default]
    Local,
    Slurm,
}

/// A job's state as sweep.yaml records it.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Pending,
    Running,
    Done,
    Failed,
    /// Stopped by Ctrl-C / SIGTERM (local) or cancelled (SLURM).
    Interrupted,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Pending => "pending",
            Status::Running => "running",
            Status::Done => "done",
            Status::Failed => "failed",
            Status::Interrupted => "interrupted",
        }
    }
}

/// One job of a sweep.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Job {
    pub index: usize,
    /// The job's overrides (the sweep's, expanded), as passed to its run.
    pub overrides: Vec<String>,
    /// Its run directory, relative to the sweep directory.
    pub run_dir: String,
    pub status: Status,
    /// The run's exit code (128 + N when killed by signal N), once it ended.
    #[serde(default)]
    pub exit_code: Option<i32>,
    /// SLURM: `ARRAYJOBID_TASK` of its latest submission.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_job: Option<String>,
    /// Its own `--config` where it differs from the sweep's (a homework's jobs
    /// run several configs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<String>,
    /// Its expected duration on this kind of machine, in seconds, from the
    /// measured rates (`expected:` line); the progress view's ETA adds them up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected_s: Option<f64>,
    /// Its own thread count where it differs from the launcher's
    /// `threads_per_job` (a homework's learner-bound runs take every core).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// Seconds it ran under the local launcher until done (its sessions added up).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
}

impl Job {
    /// Its run directory in sweep directory `dir`.
    pub fn dir(&self, dir: &Path) -> PathBuf {
        dir.join(&self.run_dir)
    }
}

/// SLURM options of a sweep, and what was submitted.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct SlurmOptions {
    #[serde(default)]
    pub partition: Option<String>,
    #[serde(default)]
    pub time: Option<String>,
    #[serde(default)]
    pub cpus_per_task: Option<usize>,
    #[serde(default)]
    pub mem: Option<String>,
    #[serde(default)]
    pub sbatch_args: Vec<String>,
    /// Array job ids, one per submission (the first, then re-runs).
    #[serde(default)]
    pub job_ids: Vec<String>,
}

/// How a sweep's jobs run.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Launcher {
    pub kind: LauncherKind,
    /// Jobs at a time; `None`: cores / threads_per_job (local), unlimited (SLURM).
    pub jobs: Option<usize>,
    pub threads_per_job: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm: Option<SlurmOptions>,
}

/// `sweep.yaml`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Sweep {
    /// `--config` as given (a name in cfgs/ or a path relative to `cwd`).
    pub config: String,
    /// The directory jobs run in.
    pub cwd: PathBuf,
    /// The cfgs/ directory the jobs read (`HAMMERLAB_CFGS` of each job).
    pub cfgs: PathBuf,
    /// UTC start time, `YYYYmmdd-HHMMSS`.
    pub created: String,
    /// The command line that created the sweep.
    pub command: String,
    /// The sweep's overrides as given, before expansion.
    pub overrides: Vec<String>,
    pub launcher: Launcher,
    pub jobs: Vec<Job>,
}

/// The file name of a sweep's job list.
pub const SWEEP_FILE: &str = "sweep.yaml";

impl Sweep {
    /// Read `DIR/sweep.yaml`.
    pub fn load(dir: &Path) -> Result<Sweep> {
        let path = dir.join(SWEEP_FILE);
        if !path.is_file() {
            return Err(
                ConfigError::new(format!("{} has no {SWEEP_FILE}: not a sweep directory", dir.display())).into()
            );
        }
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        serde_yaml::from_str(&text).with_context(|| format!("{}: not a valid {SWEEP_FILE}", path.display()))
    }

    /// Write `DIR/sweep.yaml` (atomically and durably, see [`crate::base::durable`]).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let path = dir.join(SWEEP_FILE);
        let tmp = dir.join(format!(".{SWEEP_FILE}.tmp"));
        let text = serde_yaml::to_string(self).context("cannot serialize sweep.yaml")?;
        std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
        crate::base::durable::replace_with(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))
    }

    /// Jobs are done exactly when their run dir has a `done` marker (one
    /// recorded as done whose marker is gone becomes pending); returns how many are.
    pub fn mark_finished(&mut self, dir: &Path) -> usize {
        let mut n = 0;
        for job in &mut self.jobs {
            if job.dir(dir).join("done").is_file() {
                job.status = Status::Done;
                job.exit_code = Some(0);
                n += 1;
            } else if job.status == Status::Done {
                job.status = Status::Pending;
                job.exit_code = None;
            }
        }
        n
    }

    /// Compose and validate every job (exit 2 on the first bad one).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let jobs = self.jobs.iter().map(|j| (sweep_label(j.index, &j.overrides), self.config_path(j), &j.overrides[..]));
        validate_jobs(&self.cfgs, jobs).map(|_| ())
    }

    /// The threads job `job` runs with: its own, else the launcher's.
    pub fn threads_of(&self, job: &Job) -> usize {
        job.threads.unwrap_or(self.launcher.threads_per_job).max(1)
    }

    /// The `--config` job `job` runs with: its own, else the sweep's.
    pub fn config_of<'a>(&'a self, job: &'a Job) -> &'a str {
        job.config.as_deref().unwrap_or(&self.config)
    }

    fn config_path(&self, job: &Job) -> String {
        let config = self.config_of(job);
        let as_path = Path::new(config);
        if (config.ends_with(".yaml") || config.contains('/')) && as_path.is_relative() {
            self.cwd.join(as_path).display().to_string()
        } else {
            config.to_string()
        }
    }
}

/// How a sweep's errors name job `index`.
fn sweep_label(index: usize, overrides: &[String]) -> String {
    format!("sweep job {index} ({})", overrides.join(" "))
}

/// Compose and type-check each job, given as (its name in errors, its
/// `--config`, its overrides); returns the last config's name and each job's
/// expected seconds ([`crate::jobs::expected_seconds`]).
pub fn validate_jobs<'a>(
    cfgs: &Path,
    jobs: impl IntoIterator<Item = (String, String, &'a [String])>,
) -> Result<(String, Vec<Option<f64>>), ConfigError> {
    let (mut config_name, mut expected) = (String::new(), Vec::new());
    for (label, config, overrides) in jobs {
        let checked = crate::launch::RunOptions::split(overrides)
            .and_then(|(o, _)| config::compose(cfgs, &config, &o))
            .and_then(|c| {
                crate::jobs::validate(&c)?;
                Ok(c)
            });
        match checked {
            Ok(c) => {
                expected.push(crate::jobs::expected_seconds(&c));
                config_name = c.name;
            }
            Err(e) => return Err(ConfigError { message: format!("{label}: {}", e.message), ..e }),
        }
    }
    Ok((config_name, expected))
}

/// `hammerlab --config NAME -m OVERRIDES... [--launcher ...]`: expand,
/// validate every job, create (or reopen) the sweep directory and launch.
pub fn multirun(cfgs: &Path, config: &str, overrides: &[String], args: &SweepArgs, print: bool) -> Result<()> {
    // Jobs always run with resume=true (a re-run continues them): the flag is not a grid axis.
    let (mut overrides, crate::launch::RunOptions { run_dir: explicit_dir, no_tensorboard, keep_snapshot, .. }) =
        crate::launch::RunOptions::split(overrides)?;
    // Every job's own options.
    if no_tensorboard {
        overrides.push("logging.tensorboard=false".into());
    }
    if keep_snapshot {
        overrides.push("keep_snapshot=true".into());
    }
    let grid = expand::expand(&overrides)?;
    let labelled = grid.iter().enumerate().map(|(i, o)| (sweep_label(i, o), config.to_string(), &o[..]));
    let (name, expected) = validate_jobs(cfgs, labelled)?;
    if print {
        let list: Vec<serde_yaml::Value> = grid
            .iter()
            .enumerate()
            .map(|(i, o)| serde_yaml::to_value(JobLine { index: i, overrides: o.clone() }).unwrap_or_default())
            .collect();
        crate::logging::print_out(&serde_yaml::to_string(&list).unwrap_or_default());
        return Ok(());
    }

    let cwd = std::env::current_dir().context("no current directory")?;
    let created = crate::logging::timestamp();
    let dir = match explicit_dir {
        Some(d) => d,
        None => unique(Path::new("results").join(&name).join("multirun").join(&created)),
    };
    let dir = std::path::absolute(&dir).with_context(|| format!("bad sweep directory {}", dir.display()))?;
    let threads_per_job = args.threads_per_job.unwrap_or(1).max(1);
    let kind = args.launcher.unwrap_or_default();
    let slurm = (kind == LauncherKind::Slurm).then(|| SlurmOptions {
        partition: args.slurm_partition.clone(),
        time: args.slurm_time.clone(),
        cpus_per_task: args.slurm_cpus_per_task,
        mem: args.slurm_mem.clone(),
        sbatch_args: args.sbatch_arg.clone(),
        job_ids: Vec::new(),
    });
    let jobs = grid
        .iter()
        .enumerate()
        .map(|(index, o)| {
            let name = crate::logging::rundir::override_dirname(o);
            let run_dir = if name.is_empty() { index.to_string() } else { format!("{index}_{name}") };
            let expected_s = expected[index];
            Job {
                index,
                overrides: o.clone(),
                run_dir,
                status: Status::Pending,
                exit_code: None,
                slurm_job: None,
                config: None,
                expected_s,
                threads: None,
                wall_s: None,
            }
        })
        .collect();
    let mut sweep = Sweep {
        config: config.to_string(),
        cwd: cwd.clone(),
        cfgs: std::path::absolute(cfgs).unwrap_or_else(|_| cfgs.to_path_buf()),
        created,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        overrides,
        launcher: Launcher { kind, jobs: args.jobs, threads_per_job, slurm },
        jobs,
    };

    if dir.join(SWEEP_FILE).is_file() {
        // The same sweep again: keep its record, run what is not done.
        let old = Sweep::load(&dir)?;
        let same = old.config == sweep.config
            && old.jobs.len() == sweep.jobs.len()
            && old.jobs.iter().zip(&sweep.jobs).all(|(a, b)| a.overrides == b.overrides);
        if !same {
            return Err(ConfigError::new(format!(
                "{} holds a different sweep ({} of '{}'); choose another run_dir",
                dir.display(),
                crate::logging::count(old.jobs.len(), "job"),
                old.config
            ))
            .into());
        }
        // This command's launcher settings win; earlier SLURM submissions stay on record.
        let mut launcher = sweep.launcher;
        if let (Some(new), Some(prev)) = (launcher.slurm.as_mut(), old.launcher.slurm.as_ref()) {
            new.job_ids = prev.job_ids.clone();
        }
        sweep = Sweep { launcher, ..old };
    } else if dir.read_dir().is_ok_and(|mut d| d.next().is_some()) {
        return Err(ConfigError::new(format!("{} exists and is not a sweep directory", dir.display())).into());
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create sweep directory {}", dir.display()))?;
    launch(&mut sweep, &dir)
}

#[derive(Serialize)]
struct JobLine {
    index: usize,
    overrides: Vec<String>,
}

/// `path`, or `path_1`, `path_2`, ... if it exists.
fn unique(path: PathBuf) -> PathBuf {
    let mut p = path.clone();
    let mut k = 1;
    while p.exists() {
        p = PathBuf::from(format!("{}_{k}", path.display()));
        k += 1;
    }
    p
}

/// Run (local) or submit (SLURM) what is not done of `sweep` in `dir`.
pub fn launch(sweep: &mut Sweep, dir: &Path) -> Result<()> {
    if sweep.launcher.slurm.as_ref().is_some_and(|s| !s.job_ids.is_empty()) {
        // Never submit a job twice: refuse while earlier tasks are in the queue.
        slurm::refresh(sweep, dir)?;
        let queued: Vec<String> = sweep
            .jobs
            .iter()
            .filter(|j| matches!(j.status, Status::Pending | Status::Running) && j.slurm_job.is_some())
            .map(|j| j.index.to_string())
            .collect();
        if !queued.is_empty() {
            bail!("jobs {} of this sweep are still in the SLURM queue; wait, or scancel them", queued.join(","));
        }
    }
    let skipped = sweep.mark_finished(dir);
    println!(
        "sweep: {} of '{}' in {} ({} launcher{})",
        crate::logging::count(sweep.jobs.len(), "job"),
        sweep.config,
        dir.display(),
        match sweep.launcher.kind {
            LauncherKind::Local => "local",
            LauncherKind::Slurm => "slurm",
        },
        if skipped > 0 { format!("; {skipped} done before, skipped") } else { String::new() }
    );
    match sweep.launcher.kind {
        LauncherKind::Local => local::run(sweep, dir),
        LauncherKind::Slurm => slurm::submit(sweep, dir),
    }
}

/// `hammerlab sweep run|status DIR`.
pub fn command(cmd: SweepCommand) -> Result<()> {
    match cmd {
        SweepCommand::Run { dir, jobs } => {
            let dir = std::path::absolute(&dir)?;
            let mut sweep = Sweep::load(&dir)?;
            sweep.validate()?;
            if jobs.is_some() {
                sweep.launcher.jobs = jobs;
            }
            launch(&mut sweep, &dir)
        }
        SweepCommand::Status { dir } => {
            let dir = std::path::absolute(&dir)?;
            let mut sweep = Sweep::load(&dir)?;
            match sweep.launcher.kind {
                LauncherKind::Slurm => slurm::refresh(&mut sweep, &dir)?,
                LauncherKind::Local => {
                    sweep.mark_finished(&dir);
                }
            }
            sweep.save(&dir)?;
            print!("{}", status_table(&sweep, &dir));
            Ok(())
        }
    }
}

/// One line per job: index, status, exit code, overrides, last line of its output.
pub fn status_table(sweep: &Sweep, dir: &Path) -> String {
    let mut out = String::new();
    let mut counts = std::collections::BTreeMap::new();
    for job in &sweep.jobs {
        *counts.entry(job.status.as_str()).or_insert(0) += 1;
        let code = job.exit_code.map(|c| format!("exit {c}")).unwrap_or_default();
        let last = last_line(&job.dir(dir).join("stdout.txt"));
        out.push_str(&format!(
            "{:>4} {:<11} {:<8} {}  {}\n",
            job.index,
            job.status.as_str(),
            code,
            job.overrides.join(" "),
            last
        ));
    }
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    out.push_str(&format!("{}: {}\n", dir.display(), summary.join(", ")));
    out
}

/// The last non-empty line of a text file (its last 4 KiB), or "".
pub fn last_line(path: &Path) -> String {
    last_line_where(path, |_| true)
}

/// The last non-empty line of a file's last 4 KiB that `keep` accepts.
pub fn last_line_where(path: &Path, keep: impl Fn(&str) -> bool) -> String {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else { return String::new() };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(4096)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf);
    text.lines().rev().map(str::trim).find(|l| !l.is_empty() && keep(l)).unwrap_or("").to_string()
}
