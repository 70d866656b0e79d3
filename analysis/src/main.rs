//! `hammerlab-analysis summary DIR` and `hammerlab-analysis plot DIR`
//! (also reached as `hammerlab summary` / `hammerlab plot`).

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use hammerlab_analysis::{plot, runs, summary};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "hammerlab-analysis", version, about = "Summaries and learning curves of hammerlab runs")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Table per setting: seeds, final metric mean ± std and IQM over seeds,
    /// frames to first reach the threshold, wall time.
    Summary {
        /// Folder searched recursively for runs (directories with config.yaml and eval.csv).
        dir: PathBuf,
        /// Also write the table as CSV to this file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// The run's CSV to read (e.g. `train.csv` for per-episode returns).
        #[arg(long, default_value = "eval.csv")]
        file: String,
        /// Its column for the x axis (e.g. `episode`).
        #[arg(long, default_value = "frame")]
        x: String,
        /// The eval.csv column summarised.
        #[arg(long, default_value = "episode_success")]
        metric: String,
        /// Level for "frames to first reach".
        #[arg(long, default_value_t = 0.9)]
        threshold: f64,
        /// Config keys not to group by, besides seeds (repeatable), e.g. `--ignore eval_workers`.
        #[arg(long, value_name = "KEY")]
        ignore: Vec<String>,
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
        /// The run's CSV to read (e.g. `train.csv` for per-episode returns).
        #[arg(long, default_value = "eval.csv")]
        file: String,
        /// Its column for the x axis (e.g. `episode`).
        #[arg(long, default_value = "frame")]
        x: String,
        /// The eval.csv column on the y axis.
        #[arg(long, default_value = "episode_success")]
        metric: String,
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
        /// Only runs whose config has KEY=VALUE (repeatable, all must hold).
        #[arg(long, value_name = "KEY=VALUE")]
        only: Vec<String>,
    },
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        let parts: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("hammerlab-analysis: {}", parts.join(": "));
        std::process::exit(1);
    }
}

/// Load and group the runs below `dir`, reporting skipped directories on stderr.
fn settings(
    dir: &Path,
    metric: &str,
    source: &runs::Source,
    ignore: &[String],
    only: &[String],
) -> Result<(Vec<String>, Vec<runs::Setting>)> {
    if !dir.is_dir() {
        bail!("{} is not a directory", dir.display());
    }
    let filters = runs::parse_filters(only)?;
    let loaded = runs::load_from(dir, metric, source)?;
    for (path, why) in &loaded.skipped {
        eprintln!("skipped {}: {why}", path.display());
    }
    if loaded.runs.is_empty() {
        bail!("no runs with '{metric}' in {} below {}", source.file, dir.display());
    }
    let kept = runs::filter(loaded.runs, &filters)?;
    Ok(runs::group(kept, ignore))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Summary { dir, csv, file, x, metric, threshold, ignore, only } => {
            let source = runs::Source { file, x };
            let (keys, settings) = settings(&dir, &metric, &source, &ignore, &only)?;
            let n: usize = settings.iter().map(|s| s.runs.len()).sum();
            let by = if keys.is_empty() { "nothing but seeds".to_string() } else { keys.join(", ") };
            let plural = if settings.len() == 1 { "setting" } else { "settings" };
            let runs = if n == 1 { "1 run".to_string() } else { format!("{n} runs") };
            println!("{runs} in {} {plural} below {} (grouped by {by})", settings.len(), dir.display());
            let rows = summary::summarize(&settings, threshold);
            print!("{}", summary::format_table_by(&rows, &metric, threshold, &source.x));
            if let Some(path) = csv {
                summary::write_csv(&rows, &metric, &path)?;
                println!("table: {}", path.display());
            }
        }
        Command::Plot { dir, out, file, x, metric, resamples, seed, size, ignore, only } => {
            let source = runs::Source { file, x };
            let (_, settings) = settings(&dir, &metric, &source, &ignore, &only)?;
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
            println!("curves: {}", out.display());
        }
    }
    Ok(())
}
