//! The subcommands besides training: demos, render, bench, eval, and
//! summary/plot, which hand over to the separate `hammerlab-analysis` binary.

use crate::config::{self, ConfigError};
use crate::envs::hammer::HammerConfig;
use crate::sim::render::RenderConfig;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `cfgs/demos.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DemosConfig {
    pub job: String,
    pub seed: u64,
    pub env: HammerConfig,
    pub num_demos: usize,
    pub out_dir: PathBuf,
}

/// `cfgs/render.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RenderJobConfig {
    pub job: String,
    pub seed: u64,
    pub env: HammerConfig,
    pub render: RenderConfig,
    pub episodes: usize,
    pub out: PathBuf,
}

/// `hammerlab demos`: the scripted expert's successful demos.
pub fn demos(dir: &Path, overrides: &[String]) -> Result<()> {
    let cfg: DemosConfig = config::compose(dir, "demos", overrides)?.typed()?;
    let files = crate::envs::expert::write_demos(&cfg.env, cfg.num_demos, cfg.seed, &cfg.out_dir)?;
    let lens: Vec<String> =
        files.iter().filter_map(|p| p.file_stem()?.to_str()?.rsplit('_').next().map(String::from)).collect();
    println!("wrote {} demos to {} (lengths {})", files.len(), cfg.out_dir.display(), lens.join(" "));
    Ok(())
}

/// `hammerlab render --policy expert|RUN_DIR`: an MP4 of the scripted
/// expert's episodes, or of a trained run's checkpoint on its evaluation episodes.
pub fn render(dir: &Path, policy: &str, overrides: &[String]) -> Result<()> {
    let cfg: RenderJobConfig = config::compose(dir, "render", overrides)?.typed()?;
    crate::error::require(cfg.episodes >= 1, "episodes", "must be ≥ 1 (an MP4 needs a frame)")?;
    if policy != "expert" {
        return render_run(Path::new(policy), dir, &cfg, overrides);
    }
    let camera = &cfg.render.camera;
    if camera != crate::sim::render::FREE_CAMERA {
        let model = crate::envs::hammer::HammerEnv::load_model(&cfg.env)?;
        let names = model.camera_names();
        if !names.iter().any(|n| n == camera) {
            let msg = format!("no camera '{camera}' in the scene; cameras: free, {}", names.join(", "));
            return Err(ConfigError::at("render.camera", msg).into());
        }
    }
    crate::envs::expert::render_expert_video(&cfg.env, &cfg.render, cfg.episodes, cfg.seed, &cfg.out)?;
    println!("video: {}", cfg.out.display());
    Ok(())
}

/// `hammerlab render --policy RUN_DIR`: the run's checkpoint filmed on the
/// first `episodes` of its evaluation episodes, in its own env (its
/// config.yaml), to `out` when the command line names one, else to the first
/// free `RUN_DIR/videos/render_N.mp4` (an earlier video is never overwritten).
fn render_run(run_dir: &Path, dir: &Path, cfg: &RenderJobConfig, overrides: &[String]) -> Result<()> {
    if !run_dir.join("config.yaml").is_file() {
        let msg = format!("--policy {}: neither 'expert' nor a run directory (it has no config.yaml)", run_dir.display());
        return Err(ConfigError::new(msg).into());
    }
    let keys: Vec<&str> =
        overrides.iter().map(|o| o.trim_start_matches('+').split('=').next().unwrap_or_default()).collect();
    if let Some(k) = keys.iter().find(|k| !(**k == "episodes" || **k == "out" || k.starts_with("render."))) {
        let msg = "a run is filmed in its own env and seeds (its config.yaml); with --policy RUN_DIR set only episodes, out and render.*";
        return Err(ConfigError::at(k, msg).into());
    }
    let (job, composed) = crate::launch::run_config(run_dir, dir, &[])?;
    let out = if keys.contains(&"out") {
        cfg.out.clone()
    } else {
        (1..).map(|n| run_dir.join(format!("videos/render_{n}.mp4"))).find(|p| !p.exists()).expect("some render_N.mp4 is free")
    };
    let film = crate::harness::evaluate::Filming {
        episodes: cfg.episodes,
        out,
        view: cfg.render.clone(),
        view_set: keys.iter().any(|k| k.starts_with("render.")),
    };
    let stats = (job.render)(&composed, run_dir, &film)?;
    let succeeded = stats.iter().filter(|e| e.success).count();
    println!(
        "{}: filmed {} episodes ({succeeded} successful, lengths {}) to {}",
        run_dir.display(),
        stats.len(),
        stats.iter().map(|e| e.length.to_string()).collect::<Vec<_>>().join(" "),
        film.out.display()
    );
    Ok(())
}

/// `hammerlab bench WHAT`: prints the report.
pub fn bench(dir: &Path, what: crate::bench::Bench, amount: Option<f64>) -> Result<()> {
    println!("{}", crate::bench::run(dir, what, amount)?);
    Ok(())
}

/// Replace this process with `hammerlab-analysis SUB ARGS..`, found next to
/// this binary. It is a separate crate so that polars stays out of the
/// training build.
pub fn analysis(sub: &str, args: &[String]) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let exe =
        std::env::current_exe().context("cannot locate the hammerlab binary")?.with_file_name("hammerlab-analysis");
    if !exe.is_file() {
        bail!("{} is not built: run `make analysis` (cargo build --release -p hammerlab-analysis)", exe.display());
    }
    // argv[0] "hammerlab": its usage lines say `hammerlab summary`, the command the user typed.
    let err = std::process::Command::new(&exe).arg0("hammerlab").arg(sub).args(args).exec();
    Err(err).with_context(|| format!("cannot run {}", exe.display()))
}

/// `hammerlab eval RUN_DIR`: re-evaluate a run's checkpoint with its own
/// config, print the means and write the episodes to a new `reeval_N.csv` in
/// the run directory (lengths in frames, as `eval.csv`). Videos only when
/// this command line asks (`save_video=true`), whatever the run was trained with.
pub fn eval(run_dir: &Path, dir: &Path, overrides: &[String]) -> Result<()> {
    let (job, mut composed) = crate::launch::run_config(run_dir, dir, overrides)?;
    videos_only_if_asked(&mut composed.tree, overrides);
    let r = (job.eval)(&composed, run_dir).map_err(|e| {
        // A checkpoint that does not load after overrides: name the override that reshaped the networks.
        let text = format!("{e:#}");
        if !text.contains("checkpoint") {
            return e;
        }
        let Ok((_, mut own)) = crate::launch::run_config(run_dir, dir, &[]) else { return e };
        videos_only_if_asked(&mut own.tree, overrides);
        let leaf = |v: Option<&serde_yaml::Value>| !matches!(v, Some(serde_yaml::Value::Mapping(_)));
        let changed = config::all_keys(&composed.tree).into_iter().find(|k| {
            let (new, old) = (config::lookup(&composed.tree, k), config::lookup(&own.tree, k));
            new != old && leaf(new) && leaf(old)
        });
        match changed {
            Some(k) => {
                let was = config::lookup(&own.tree, &k).map(config::scalar_text).unwrap_or_else(|| "unset".into());
                ConfigError::at(
                    &k,
                    format!(
                        "the checkpoint was trained with {k}={was} and does not load with the override ({})",
                        crate::error::one_line(&e)
                    ),
                )
                .into()
            }
            None => e,
        }
    })?;
    let csv = write_reeval_csv(run_dir, &r)?;
    println!(
        "{}: {} episodes, success {:.3}, mean reward {:.3}, mean length {:.1} frames; wrote {}",
        run_dir.display(),
        r.episodes.len(),
        r.success_rate,
        r.mean_reward,
        r.mean_length,
        csv.display()
    );
    Ok(())
}

/// `save_video` off in a run's config tree unless `overrides` set it: a run
/// trained with videos does not film every re-evaluation.
fn videos_only_if_asked(tree: &mut serde_yaml::Value, overrides: &[String]) {
    let asked = overrides.iter().any(|o| o.trim_start_matches('+').split('=').next() == Some("save_video"));
    if let (false, serde_yaml::Value::Mapping(m)) = (asked, tree) {
        if let Some(v) = m.get_mut("save_video") {
            *v = serde_yaml::Value::Bool(false);
        }
    }
}

/// Columns of `reeval_N.csv`: one row per episode.
pub const REEVAL_COLUMNS: &[&str] = &["episode", "episode_reward", "episode_success", "episode_length"];

/// Write `r`'s episodes to the first free `reeval_N.csv` (N from 1) in
/// `run_dir`; an earlier one is never overwritten.
pub fn write_reeval_csv(run_dir: &Path, r: &crate::harness::evaluate::EvalResult) -> Result<PathBuf> {
    use std::io::Write;
    let mut text = REEVAL_COLUMNS.join(",");
    text.push('\n');
    for (k, e) in r.episodes.iter().enumerate() {
        text.push_str(&format!("{k},{:?},{},{}\n", e.reward, u8::from(e.success), e.length));
    }
    for n in 1.. {
        let path = run_dir.join(format!("reeval_{n}.csv"));
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                f.write_all(text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
                return Ok(path);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(anyhow::Error::from(e).context(format!("cannot create {}", path.display()))),
        }
    }
    unreachable!("some reeval_N.csv is free")
}

/// `hammerlab trace --config NAME --actions FILE`: the job's env stepped with
/// the file's actions (see [`crate::jobs::Job::trace`]), as CSV on stdout. A
/// reader that closes stdout early (`| head`) ends the trace normally: exit 0,
/// nothing on stderr.
pub fn trace(dir: &Path, name: &str, actions: &Path, overrides: &[String]) -> Result<()> {
    let composed = config::compose(dir, name, overrides)?;
    let job = crate::jobs::of(&composed)?;
    (job.validate)(&composed)?;
    let text = if actions == Path::new("-") {
        std::io::read_to_string(std::io::stdin()).context("cannot read actions from stdin")?
    } else {
        std::fs::read_to_string(actions).with_context(|| format!("cannot read actions file {}", actions.display()))?
    };
    let mut parsed = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let values: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse::<f64>).collect();
        match values {
            Ok(v) => parsed.push((i + 1, v)),
            Err(_) => return Err(ConfigError::new(format!("actions line {}: '{line}' is not numbers", i + 1)).into()),
        }
    }
    crate::logging::ended_by_reader((job.trace)(&composed, &parsed))
}

#[cfg(test)]
mod tests {
    use crate::harness::evaluate::{EpisodeStats, EvalResult};

    #[test]
    fn a_reevaluation_csv_never_overwrites_an_earlier_one() {
        let dir = std::env::temp_dir().join(format!("hl-reeval-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let result = |length| EvalResult {
            episodes: vec![EpisodeStats { reward: 0.5, success: true, length }],
            mean_reward: 0.5,
            success_rate: 1.0,
            mean_length: length as f64,
        };
        let first = super::write_reeval_csv(&dir, &result(100)).unwrap();
        let second = super::write_reeval_csv(&dir, &result(60)).unwrap();
        assert_eq!((first.file_name().unwrap(), second.file_name().unwrap()), ("reeval_1.csv".as_ref(), "reeval_2.csv".as_ref()));
        assert_eq!(std::fs::read_to_string(&first).unwrap(), "episode,episode_reward,episode_success,episode_length\n0,0.5,1,100\n");
        assert!(std::fs::read_to_string(&second).unwrap().ends_with("0,0.5,1,60\n"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
