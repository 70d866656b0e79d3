//! `hammerlab summary DIR` and `hammerlab plot DIR` (this binary,
//! hammerlab-analysis, is what `hammerlab summary` / `hammerlab plot` run).

use anyhow::{bail, Result};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use hammerlab_analysis::{plot, runs, summary};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "hammerlab", version, about = "Summaries and learning curves of hammerlab runs")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Table per setting: seeds, final metric mean ± std, IQM and a 95 %
    /// bootstrap interval over seeds, frames to first reach the threshold, wall time.
    Summary {
        /// Folder searched recursively for runs (directories with config.yaml and
        /// eval.csv; any of a run's CSVs may be gzipped instead, eval.csv.gz).
        dir: PathBuf,
        /// Also write the table as CSV to this file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// The run's CSV to read (e.g. `train.csv` for per-episode returns; FILE.gz where FILE is absent).
        #[arg(long, default_value = "eval.csv")]
        file: String,
        /// Its column for the x axis (e.g. `episode`).
        #[arg(long, default_value = "frame")]
        x: String,
        /// The column summarised [default: the job's: episode_success where the
        /// CSV has it, else episode_reward (the CS224R gridworld)].
        #[arg(long)]
        metric: Option<String>,
        /// Level for "frames to first reach" [default: 0.9 for a rate, a metric
        /// whose values all lie in [0, 1]; the column is left out for others].
        #[arg(long)]
        threshold: Option<f64>,
        /// Also count the seeds whose final value is at or above LEVEL (a
        /// course's bar, e.g. `--bar 0.25`).
        #[arg(long, value_name = "LEVEL")]
        bar: Option<f64>,
        /// Config keys not to group by, besides seeds (repeatable), e.g. `--ignore save_video`.
        #[arg(long, value_name = "KEY")]
        ignore: Vec<String>,
        /// Split on a key that is ignored by default (repeatable): the compute-only
        /// keys eval_workers, agent.learner_threads, learner_threads, env_threads, planner.threads.
        #[arg(long, value_name = "KEY")]
        group_by: Vec<String>,
        /// Only runs whose config has KEY=VALUE (repeatable, all must hold),
        /// e.g. `--only ppo.step_per_minibatch=false`.
        #[arg(long, value_name = "KEY=VALUE")]
        only: Vec<String>,
    },
    /// Learning curves: mean over seeds per setting with a 95 % bootstrap band.
    Plot {
        /// Folder searched recursively for runs.
        dir: PathBuf,
        /// Output PNG (default DIR/curves.png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The run's CSV to read (e.g. `train.csv` for per-episode returns; FILE.gz where FILE is absent).
        #[arg(long, default_value = "eval.csv")]
        file: String,
        /// Its column for the x axis (e.g. `episode`).
        #[arg(long, default_value = "frame")]
        x: String,
        /// The column on the y axis [default: the job's, as for summary].
        #[arg(long)]
        metric: Option<String>,
        /// Bootstrap resamples over seeds.
        #[arg(long, default_value_t = 1000)]
        resamples: usize,
        /// Seed of the bootstrap resampling.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Image width and height in pixels.
        #[arg(long, num_args = 2, value_names = ["W", "H"], default_values_t = [1200, 750])]
        size: Vec<u32>,
        /// Config keys not to group by, besides seeds (repeatable).
        #[arg(long, value_name = "KEY")]
        ignore: Vec<String>,
        /// Split on a compute-only key that is ignored by default (repeatable).
        #[arg(long, value_name = "KEY")]
        group_by: Vec<String>,
        /// Only runs whose config has KEY=VALUE (repeatable, all must hold).
        #[arg(long, value_name = "KEY=VALUE")]
        only: Vec<String>,
    },
}

fn main() {
    // Usage lines say `hammerlab summary`: the command the README and users type.
    let matches = Cli::command().bin_name("hammerlab").get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let Err(e) = run(cli) {
        let parts: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("hammerlab: {}", parts.join(": "));
        std::process::exit(1);
    }
}

/// Load and group the runs below `dir`, reporting skipped directories and
/// repeated seeds on stderr.
fn settings(
    dir: &Path,
    metric: Option<&str>,
    source: &runs::Source,
    ignore: &[String],
    group_by: &[String],
    only: &[String],
) -> Result<(Vec<String>, Vec<runs::Setting>)> {
    if !dir.is_dir() {
        bail!("{} is not a directory", dir.display());
    }
    for k in group_by {
        if !runs::COMPUTE_ONLY.contains(&k.as_str()) {
            bail!("--group-by {k}: only the keys left out by default can be asked for ({}); every other key that differs already splits settings", runs::COMPUTE_ONLY.join(", "));
        }
        if ignore.contains(k) {
            bail!("--group-by {k} and --ignore {k} contradict each other");
        }
    }
    let filters = runs::parse_filters(only)?;
    let loaded = runs::load_with(dir, metric, source)?;
    for (path, why) in &loaded.skipped {
        eprintln!("skipped {}: {why}", path.display());
    }
    if loaded.runs.is_empty() {
        match metric {
            Some(m) => bail!("no runs with '{m}' in {} below {}", source.file, dir.display()),
            None => bail!("no runs with a {} to summarise below {}", source.file, dir.display()),
        }
    }
    let kept = runs::filter(loaded.runs, &filters)?;
    let mut ignored = ignore.to_vec();
    ignored.extend(group_by.iter().map(|k| format!("!{k}")));
    let (keys, settings) = runs::group(kept, &ignored);
    for (setting, seed, n) in runs::duplicate_seeds(&settings) {
        eprintln!("warning: setting '{setting}' has {n} runs with seed={seed}: each counts as a seed");
    }
    Ok((keys, settings))
}

/// The settings split by the metric their runs are summarised by (one group
/// unless jobs with different default metrics share the folder).
fn by_metric(settings: Vec<runs::Setting>) -> Vec<(String, Vec<runs::Setting>)> {
    let mut out: Vec<(String, Vec<runs::Setting>)> = Vec::new();
    for s in settings {
        let m = s.runs.first().map(|r| r.metric.clone()).unwrap_or_default();
        match out.iter_mut().find(|(k, _)| *k == m) {
            Some((_, v)) => v.push(s),
            None => out.push((m, vec![s])),
        }
    }
    out
}

/// Standard output that ends quietly when its reader goes away (`| head`).
fn out(text: &str) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(text.as_bytes()).and_then(|_| o.flush());
}

fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// `HEAD (grouped by K1, K2, ...)` within `width` characters: the keys that
/// fit, then how many more (every setting's values are in the table's key).
fn grouped_line(head: &str, keys: &[String], width: usize) -> String {
    if keys.is_empty() {
        return format!("{head} (grouped by nothing but seeds)");
    }
    let full = format!("{head} (grouped by {})", keys.join(", "));
    if full.chars().count() <= width {
        return full;
    }
    let mut shown: Vec<&str> = Vec::new();
    for (i, k) in keys.iter().enumerate() {
        let rest = keys.len() - i - 1;
        let mut try_keys = shown.clone();
        try_keys.push(k);
        let line = format!("{head} (grouped by {}, and {rest} more keys)", try_keys.join(", "));
        if line.chars().count() > width {
            break;
        }
        shown = try_keys;
    }
    if shown.is_empty() {
        return format!("{head} (grouped by {} keys)", keys.len());
    }
    format!("{head} (grouped by {}, and {} more keys)", shown.join(", "), keys.len() - shown.len())
}

/// Whether every value of the settings' runs lies in [0, 1] (a rate).
fn is_rate(settings: &[runs::Setting]) -> bool {
    settings.iter().flat_map(|s| &s.runs).flat_map(|r| &r.values).all(|v| !v.is_finite() || (0.0..=1.0).contains(v))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Summary { dir, csv, file, x, metric, threshold, bar, ignore, group_by, only } => {
            let source = runs::Source { file, x };
            let (keys, settings) = settings(&dir, metric.as_deref(), &source, &ignore, &group_by, &only)?;
            // Run directories (a CSV with label columns gives several series per run).
            let n = settings.iter().flat_map(|s| &s.runs).map(|r| &r.path).collect::<std::collections::BTreeSet<_>>().len();
            let head = format!("{} in {} below {}", count(n, "run"), count(settings.len(), "setting"), dir.display());
            out(&format!("{}\n", grouped_line(&head, &keys, summary::MAX_WIDTH)));
            let groups = by_metric(settings);
            if csv.is_some() && groups.len() > 1 {
                let names: Vec<&str> = groups.iter().map(|(m, _)| m.as_str()).collect();
                bail!("--csv: the runs have different metrics ({}); choose one with --metric", names.join(", "));
            }
            for (metric, settings) in &groups {
                let shown = threshold.or_else(|| is_rate(settings).then_some(0.9));
                let rows = summary::summarize_with(settings, shown.unwrap_or(f64::NAN), bar);
                if groups.len() > 1 {
                    out(&format!("\n{metric}:\n"));
                }
                out(&summary::format_table_with(&rows, metric, shown, &source.x));
                if let Some(path) = &csv {
                    summary::write_csv(&rows, metric, path)?;
                    out(&format!("table: {}\n", path.display()));
                }
            }
        }
        Command::Plot { dir, out, file, x, metric, resamples, seed, size, ignore, group_by, only } => {
            let source = runs::Source { file, x };
            let (_, settings) = settings(&dir, metric.as_deref(), &source, &ignore, &group_by, &only)?;
            // One y axis: the metric of the most settings; the others are named.
            let mut groups = by_metric(settings);
            groups.sort_by_key(|(_, s)| std::cmp::Reverse(s.len()));
            for (m, s) in &groups[1..] {
                eprintln!("left out {} summarised by {m}: `--metric {m}` plots them", count(s.len(), "setting"));
            }
            let (metric, settings) = groups.into_iter().next().expect("settings() returns at least one run");
            let out = out.unwrap_or_else(|| dir.join("curves.png"));
            let name = dir.canonicalize().unwrap_or(dir.clone());
            let name = name.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let opts = plot::PlotOptions {
                title: format!("{name}: {metric}, mean over seeds with 95% bootstrap CI"),
                metric,
                x: source.x.clone(),
                out: out.clone(),
                size: (size[0], size[1]),
                resamples,
                seed,
            };
            plot::draw(&plot::curves(&settings, resamples, seed), &opts)?;
            self::out(&format!("curves: {}\n", out.display()));
        }
    }
    Ok(())
}
