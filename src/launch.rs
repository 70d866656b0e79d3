//! One run of a job, from a composed config to a finished run directory:
//! the run-level overrides (`run_dir=`, `resume=`), the resume checks, the
//! run directory, the wall clock, and the `done` marker or the stop line.

use crate::config::{self, Composed};
use crate::error::{one_line, ConfigError};
use crate::jobs::Job;
use crate::logging::RunDir;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// What the command line says about where and how a run goes, besides the
/// config: `run_dir=PATH`, `resume=true|false` and `overwrite=true|false`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    pub run_dir: Option<PathBuf>,
    /// Continue the run in `run_dir` from its snapshot.
    pub resume: bool,
    /// Replace a run already in `run_dir` (every file of it removed first).
    pub overwrite: bool,
    /// `logging.tensorboard=false`: no TensorBoard event file beside the CSVs.
    pub no_tensorboard: bool,
    /// `keep_snapshot=true`: a finished run keeps its last snapshot, so a
    /// later `resume=true` with a larger length continues it.
    pub keep_snapshot: bool,
}

fn flag(key: &str, v: &str) -> Result<bool, ConfigError> {
    match v {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(ConfigError { key: Some(key.into()), message: format!("{key}={v}: expected true or false") }),
    }
}

impl RunOptions {
    /// Split `run_dir=`, `resume=`, `overwrite=` and `logging.tensorboard=` off
    /// the overrides; the rest are config overrides.
    pub fn split(overrides: &[String]) -> Result<(Vec<String>, RunOptions), ConfigError> {
        let mut rest = Vec::new();
        let mut opts = RunOptions::default();
        for o in overrides {
            if let Some(p) = o.strip_prefix("run_dir=") {
                opts.run_dir = Some(PathBuf::from(p));
            } else if let Some(v) = o.strip_prefix("resume=") {
                opts.resume = flag("resume", v)?;
            } else if let Some(v) = o.strip_prefix("overwrite=") {
                opts.overwrite = flag("overwrite", v)?;
            } else if let Some(v) = o.strip_prefix("logging.tensorboard=") {
                opts.no_tensorboard = !flag("logging.tensorboard", v)?;
            } else if let Some(v) = o.strip_prefix("keep_snapshot=") {
                opts.keep_snapshot = flag("keep_snapshot", v)?;
            } else {
                rest.push(o.clone());
            }
        }
        Ok((rest, opts))
    }

    /// `resume=true` needs the directory it continues, and excludes `overwrite=true`.
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.resume && self.run_dir.is_none() {
            let message = "resume=true needs run_dir=DIR, the run directory to continue".to_string();
            return Err(ConfigError { key: Some("resume".into()), message });
        }
        if self.resume && self.overwrite {
            let message =
                "resume=true and overwrite=true contradict each other: continue the run or replace it".to_string();
            return Err(ConfigError { key: Some("overwrite".into()), message });
        }
        Ok(())
    }

    /// A fresh run never lands on an old one: a `run_dir` that holds a run
    /// (its `config.yaml`, `log.txt` or `done`) is refused, or emptied with
    /// `overwrite=true`.
    pub fn claim(&self) -> Result<(), ConfigError> {
        let Some(dir) = self.run_dir.as_ref().filter(|_| !self.resume) else { return Ok(()) };
        let holds = ["config.yaml", "log.txt", "done"].iter().find(|f| dir.join(f).exists());
        match (holds, self.overwrite) {
            (None, _) => Ok(()),
            (Some(f), false) => Err(ConfigError::at(
                "run_dir",
                format!(
                    "{} already holds a run (its {f}): resume=true continues it, overwrite=true replaces it, \
                     or choose another run_dir",
                    dir.display()
                ),
            )),
            (Some(_), true) => {
                // Only a folder that is a hammerlab run is emptied: its config.yaml names a job.
                let is_run = std::fs::read_to_string(dir.join("config.yaml"))
                    .ok()
                    .and_then(|t| serde_yaml::from_str::<serde_yaml::Value>(&t).ok())
                    .is_some_and(|v| matches!(v.get("job"), Some(serde_yaml::Value::String(_))));
                if !is_run {
                    let msg = format!(
                        "{} is not a hammerlab run directory (no config.yaml naming a job): overwrite=true removes \
                         only runs; choose another run_dir",
                        dir.display()
                    );
                    return Err(ConfigError::at("overwrite", msg));
                }
                std::fs::remove_dir_all(dir).map_err(|e| {
                    ConfigError::at("overwrite", format!("cannot remove the old run in {}: {e}", dir.display()))
                })
            }
        }
    }
}

/// The first dotted key at which two config trees differ: the first key (in
/// the order of [`config::all_keys`], `a`'s keys before those only in `b`)
/// whose values differ and are not both mappings.
fn first_difference(a: &serde_yaml::Value, b: &serde_yaml::Value) -> Option<String> {
    use serde_yaml::Value;
    let mut keys = config::all_keys(a);
    keys.extend(config::all_keys(b));
    keys.into_iter()
        .find(|k| {
            let (x, y) = (config::lookup(a, k), config::lookup(b, k));
            x != y && !matches!((x, y), (Some(Value::Mapping(_)), Some(Value::Mapping(_))))
        })
        .or_else(|| (a != b).then(|| "(top level)".to_string()))
}

/// What `resume=true` finds in the run directory.
enum ResumeCheck {
    /// Finished before: nothing to do.
    Done,
    /// Continue (from the snapshot if there is one, else from the start).
    Go,
}

/// The keys that set thread counts alone (the same CSVs for any value, each
/// job's tests check it): a resumed run may change them.
pub const COMPUTE_ONLY: &[&str] = &["eval_workers", "agent.learner_threads", "learner_threads", "env_threads", "planner.threads"];

/// A run directory with a snapshot (or a finished run) continues only with
/// its own config (its thread counts aside, [`COMPUTE_ONLY`]); one with neither starts over, whatever it held.
fn check_resume(job: &Job, composed: &Composed, dir: &Path) -> Result<ResumeCheck, ConfigError> {
    let cfg_path = dir.join("config.yaml");
    let done = dir.join("done").is_file();
    let snapshot = dir.join(crate::snapshot::FILE).is_file();
    if !done && !snapshot {
        return Ok(ResumeCheck::Go);
    }
    let mut longer = false;
    if let Ok(text) = std::fs::read_to_string(&cfg_path) {
        let old: serde_yaml::Value = serde_yaml::from_str(&text)
            .map_err(|e| ConfigError::new(format!("{}: not YAML ({e})", cfg_path.display())))?;
        let new: serde_yaml::Value = serde_yaml::from_str(&composed.to_yaml())
            .map_err(|e| ConfigError::new(format!("resolved config is not YAML ({e})")))?;
        // Keys added since the run started read as their defaults on both sides.
        let (mut old, new) = ((job.filled)(&old).unwrap_or(old), (job.filled)(&new).unwrap_or(new));
        if let Some(k) = job.length_key {
            longer = lengthen(&mut old, &new, k, done && !snapshot, dir)?;
        }
        // Thread counts change the speed, never the numbers: a run may continue with others.
        for key in COMPUTE_ONLY {
            if let (Some(v), Some(_)) = (config::lookup(&new, key).cloned(), config::lookup(&old, key)) {
                let _ = config::set(&mut old, key, v);
            }
        }
        if let Some(key) = first_difference(&old, &new) {
            let what = if done { "a finished run" } else { "a snapshot" };
            let val =
                |t: &serde_yaml::Value| config::lookup(t, &key).map(config::scalar_text).unwrap_or("unset".into());
            return Err(ConfigError::new(format!(
                "resume=true: the config differs from {} at '{key}' (the run has {key}={}, this command {key}={}; {} \
                 holds {what}); resume with the run's own overrides (`hammerlab resume DIR`), or delete {} to start over",
                cfg_path.display(),
                val(&old),
                val(&new),
                dir.display(),
                if done { "the folder".to_string() } else { crate::snapshot::FILE.to_string() }
            )));
        }
    }
    // A finished run that kept its snapshot (`keep_snapshot=true`) continues to a larger length.
    Ok(if done && !longer { ResumeCheck::Done } else { ResumeCheck::Go })
}

/// A run's length key may be raised on resume (nothing else): a stopped run
/// continues further. `old` takes the new length when it is raised; a lower
/// one, or a raised one for a finished run without a snapshot (`done`: it
/// kept none), is refused. Returns whether the length was raised.
fn lengthen(
    old: &mut serde_yaml::Value,
    new: &serde_yaml::Value,
    key: &str,
    done: bool,
    dir: &Path,
) -> Result<bool, ConfigError> {
    let (Some(was), Some(now)) = (
        config::lookup(old, key).and_then(serde_yaml::Value::as_u64),
        config::lookup(new, key).and_then(serde_yaml::Value::as_u64),
    ) else {
        return Ok(false);
    };
    if now < was {
        return Err(ConfigError::at(
            key,
            format!("resume=true: {key}={now} is below the run's {key}={was}; a resume can raise a run's length, not lower it"),
        ));
    }
    if now > was && done {
        return Err(ConfigError::at(
            key,
            format!(
                "resume=true: {} finished at {key}={was} and keeps no snapshot to continue from (a run started \
                 with keep_snapshot=true keeps one); run {key}={now} in another run_dir",
                dir.display()
            ),
        ));
    }
    config::set(old, key, serde_yaml::Value::from(now))?;
    Ok(now > was)
}

/// Run `job` on `composed` (validated already) in its run directory: refuse
/// or skip a resume that cannot continue, write `done` when it finishes, a
/// stop line when it does not.
pub fn execute(job: &Job, composed: &Composed, opts: RunOptions) -> Result<()> {
    opts.check()?;
    // The files the config names, before anything is written.
    (job.files)(composed)?;
    if let (true, Some(d)) = (opts.resume, &opts.run_dir) {
        if let ResumeCheck::Done = check_resume(job, composed, d)? {
            println!("{}: finished before ('done' is there); nothing to resume", d.display());
            return Ok(());
        }
    }
    opts.claim()?;
    if let (true, Some(d)) = (opts.resume, &opts.run_dir) {
        // A finished run continued further is not finished until it ends again.
        let _ = std::fs::remove_file(d.join("done"));
    }
    let keep_snapshot = opts.keep_snapshot;
    let mut run = open_run_dir(composed, opts.run_dir)?;
    run.resume = opts.resume;
    if !opts.resume {
        // A fresh run in a folder that held no run: no stray snapshot may be resumed later.
        let _ = std::fs::remove_file(run.file(crate::snapshot::FILE));
    }
    if !opts.no_tensorboard {
        run.enable_tensorboard(&composed.to_yaml());
    }
    let t0 = std::time::Instant::now();
    let result = (job.run)(composed, &mut run);
    let result = result.and(run.close_tensorboard());
    // The whole run's wall time, segments before a resume included.
    let wall = run.resumed_after_s + t0.elapsed().as_secs_f64();
    match &result {
        Ok(()) => {
            run.say(&format!("done in {wall:.1} s; results in {}", run.path.display()))?;
            // Marks a finished run (sweeps skip these on re-runs).
            std::fs::write(run.file("done"), format!("wall_time_s: {wall:.3}\n"))?;
            // Without keep_snapshot=true a finished run is never resumed: its snapshot would only take space.
            if !keep_snapshot {
                let _ = std::fs::remove_file(run.file(crate::snapshot::FILE));
            }
        }
        Err(e) => {
            let _ = run.log(&format!("stopped after {wall:.1} s: {}", one_line(e)));
            println!("stopped after {wall:.1} s; rows written so far are in {}", run.path.display());
            if let Some(frame) = crate::harness::snapshot_frame(&run.path) {
                println!(
                    "a snapshot at frame {frame} is there: `hammerlab resume {}` continues from it",
                    run.path.display()
                );
            }
        }
    }
    result
}

/// `hammerlab resume RUN_DIR`: continue a run with its own `config.yaml`
/// (what `--config ... run_dir=RUN_DIR resume=true` with the run's overrides does).
pub fn resume(run_dir: &Path, cfgs: &Path) -> Result<()> {
    let (job, composed) = run_config(run_dir, cfgs, &[])?;
    let no_tensorboard = run_dir.join(crate::snapshot::FILE).is_file() && !has_event_file(run_dir);
    let opts =
        RunOptions { run_dir: Some(run_dir.to_path_buf()), resume: true, overwrite: false, no_tensorboard, keep_snapshot: false };
    execute(job, &composed, opts)
}

/// Whether a run directory holds a TensorBoard event file: `hammerlab resume`
/// continues a snapshot of a run started with `logging.tensorboard=false` without one.
fn has_event_file(dir: &Path) -> bool {
    crate::logging::tensorboard::event_files(dir).is_ok_and(|f| !f.is_empty())
}

/// A run directory's own `config.yaml` with `overrides` applied, its job, checked
/// (`hammerlab resume`, `hammerlab eval`).
pub fn run_config(run_dir: &Path, cfgs: &Path, overrides: &[String]) -> Result<(&'static Job, Composed)> {
    let cfg_path = run_dir.join("config.yaml");
    if !cfg_path.is_file() {
        return Err(ConfigError::new(format!("{} has no config.yaml: not a run directory", run_dir.display())).into());
    }
    let Some(path) = cfg_path.to_str() else {
        return Err(ConfigError::new(format!("{}: not a UTF-8 path", cfg_path.display())).into());
    };
    let composed = config::compose(cfgs, path, overrides)?;
    let job = crate::jobs::of(&composed)?;
    (job.validate)(&composed)?;
    Ok((job, composed))
}

/// Create the run directory (default `results/<config>/<time>_<overrides>/`).
pub fn open_run_dir(composed: &Composed, explicit: Option<PathBuf>) -> Result<RunDir> {
    let path =
        explicit.unwrap_or_else(|| RunDir::default_path(Path::new("results"), &composed.name, &composed.overrides));
    let mut run = RunDir::create(path, &composed.to_yaml())?;
    run.say(&format!("run directory: {}", run.path.display()))?;
    run.log(&format!("command: {}", std::env::args().collect::<Vec<_>>().join(" ")))?;
    run.log(&crate::sim::physics::describe())?;
    if let Some(line) = crate::jobs::expected_line(composed) {
        run.say(&line)?;
    }
    Ok(run)
}
