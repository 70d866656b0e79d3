//! Command-line entry: parse arguments, compose the config, hand the run to
//! its job (`crate::jobs`, `crate::launch`) or a subcommand to
//! `crate::cli::commands`, and turn every error into one line on stderr with its
//! exit code (`crate::error`). Nothing below this module imports it.

use crate::config::{self, ConfigError};
use crate::error::{exit_code, one_line};
use crate::launch::{self, RunOptions};
use crate::{jobs, logging};

pub mod commands;
use anyhow::Result;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "hammerlab",
    version,
    about = "Headless MuJoCo experiment runner for online RL",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// Config to run: a name in cfgs/ (without .yaml) or a path to a YAML file.
    #[arg(long, short = 'c')]
    pub config: Option<String>,
    /// Print the resolved config as YAML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Print each numeric key's valid range (checked before a run starts) and exit.
    #[arg(long)]
    pub print_ranges: bool,
    /// Overrides: key=value, +key=value (add), ++key=value (force), ~key (delete).
    /// `run_dir=PATH` chooses the run directory (with -m: the sweep directory);
    /// `resume=true` with `run_dir=` continues a stopped run from its last snapshot.
    pub overrides: Vec<String>,
    #[command(flatten)]
    pub sweep: crate::sweep::SweepArgs,
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Write the scripted expert's successful demos (cfgs/demos.yaml) to `demos/`.
    Demos {
        /// Overrides of cfgs/demos.yaml.
        overrides: Vec<String>,
    },
    /// Render episodes of a policy to MP4 (cfgs/render.yaml).
    Render {
        /// Which policy: `expert` (the scripted one) or a run directory, whose
        /// checkpoint is filmed on its evaluation episodes (to RUN_DIR/videos/render_N.mp4
        /// unless `out=` is given; with a run only `episodes`, `out` and `render.*` apply).
        #[arg(long, default_value = "expert")]
        policy: String,
        /// Overrides of cfgs/render.yaml.
        overrides: Vec<String>,
    },
    /// Benchmarks: `env` (hammer env vs raw mj_step, rendering), `learner`, `rollout` (PPO collection vs env),
    /// `her` (Fetch physics, env, HER sampling, DDPG updates; a push run's time budget),
    /// `mpc` (the MPC planner vs the bare mj_steps of its rollouts).
    Bench {
        #[arg(value_enum)]
        what: crate::bench::Bench,
        /// Seconds per case (env, her), rounds (learner), agent steps per case (rollout) or planning steps per task (mpc).
        #[arg(long)]
        amount: Option<f64>,
    },
    /// Table per setting of the runs below DIR: `hammerlab summary DIR [--csv OUT]`
    /// (runs hammerlab-analysis, built by `make analysis`; `--help` lists its options).
    #[command(disable_help_flag = true)]
    Summary {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Learning curves of the runs below DIR: `hammerlab plot DIR [--out PNG] [--metric M]`
    /// (runs hammerlab-analysis, built by `make analysis`; `--help` lists its options).
    #[command(disable_help_flag = true)]
    Plot {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Continue a stopped run from its last snapshot, with the run's own
    /// config.yaml (no overrides to retype): `hammerlab resume RUN_DIR`.
    Resume { run_dir: PathBuf },
    /// Re-evaluate a run's checkpoint: `hammerlab eval RUN_DIR [num_eval_episodes=..] [save_video=true]`.
    Eval {
        run_dir: PathBuf,
        /// Overrides of the run's config.yaml.
        overrides: Vec<String>,
    },
    /// Step a config's env by hand and print one CSV row per step:
    /// `hammerlab trace --config a2c --actions FILE` (`-` reads stdin; one
    /// action a line, whitespace-separated numbers). Writes nothing to results/.
    Trace {
        #[arg(long, short = 'c')]
        config: String,
        #[arg(long)]
        actions: PathBuf,
        /// Overrides of the config (`seed=`, `env.init_state=[...]`).
        overrides: Vec<String>,
    },
    /// Sweeps started with -m: `sweep run DIR` runs what is not done, `sweep status DIR`.
    #[command(subcommand)]
    Sweep(crate::sweep::SweepCommand),
    /// A whole homework: every run its handout asks for (3 seeds per setting),
    /// then DIR/README.md answering it: `hammerlab homework csci699-hw2`
    /// (also cs224r-hw2-2026, cs224r-hw2-2025, fetch-her). Rerun to continue.
    Homework(crate::homework::HomeworkArgs),
}

/// Parse `std::env::args`, run, and return the process exit code.
pub fn main() -> i32 {
    // `hammerlab help summary|plot` is `hammerlab summary|plot --help`: their options live in hammerlab-analysis.
    let args: Vec<String> = std::env::args().collect();
    if let [_, help, sub] = args.as_slice() {
        if help == "help" && (sub == "summary" || sub == "plot") {
            let e = commands::analysis(sub, &["--help".to_string()]).unwrap_err();
            eprintln!("hammerlab: {}", one_line(&e));
            return 1;
        }
    }
    let dir = config::cfgs_dir();
    let help = format!(
        "Configs (--config NAME; in {}{}), the file of each one's job, and what it runs:\n{}\n\nExamples:\n  hammerlab --config gridworld scenario=2\n  hammerlab --config off_policy agent.num_critics=10 utd=5\n  hammerlab --config off_policy --print-config\n  hammerlab --config gridworld -m 'seed=range(1,4)' alpha=0.1,0.2 --jobs 2",
        dir.display(),
        config::shipped_note(&dir),
        config_table(&dir)
    );
    // `--version` names the MuJoCo library this process runs on (Debian's or the fast one).
    let version: &'static str =
        Box::leak(format!("{} · {}", env!("CARGO_PKG_VERSION"), crate::sim::physics::describe()).into_boxed_str());
    let matches = match Cli::command().version(version).after_help(help).try_get_matches() {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return 2;
        }
    };
    logging::install_interrupt_handler();
    match run(cli, &dir) {
        Ok(()) => 0,
        Err(e) => {
            let code = exit_code(&e);
            eprintln!("hammerlab: {}", one_line(&e));
            code
        }
    }
}

/// What each shipped config is for, and the handout problem it answers (`--help`).
const ABOUT: &[(&str, &str)] = &[
    ("a2c", "A2C on cart-pole, the course notebook's settings (USC CSCI699 HW2 P2)"),
    ("dqn", "DQN on the custom gridworlds, sparse vs shaped rewards (USC CSCI699 HW2 P3)"),
    ("gridworld", "tabular Q-learning on the 5x4 gridworld, three reward scenarios (CS224R HW2 2026 P1)"),
    ("her", "DDPG + HER on Fetch reach/push, OpenAI baselines' defaults (IIT Kharagpur AI61009 motion planning)"),
    ("her_report", "DDPG + HER with the seed report's own settings (IIT Kharagpur AI61009 motion planning)"),
    ("mpc", "predictive-sampling MPC with designed costs, hand or quadruped (CS224R HW2 2025 P1)"),
    ("off_policy", "BC + N-critic off-policy actor-critic on the hammer (CS224R HW2 2026 P3)"),
    ("on_policy", "PPO with a reverse-KL penalty to a BC reference on the hammer (CS224R HW2 2026 P2)"),
    ("policy_iteration", "policy / value iteration on a 3-state, 2-action MDP (USC CSCI699 HW2 P1c)"),
    ("tabular", "tabular Q-learning on the custom gridworlds, the DQN's comparison (USC CSCI699 HW2 P3)"),
];

/// The runnable configs (their `job:` is in the job table), one a line with
/// its purpose: [`ABOUT`]'s, else the file's first comment line. The
/// subcommands' configs (demos, render) are named apart.
fn config_table(dir: &Path) -> String {
    let names = config::list_configs(dir);
    let mut lines = Vec::new();
    let mut others = Vec::new();
    let width = names.iter().map(String::len).max().unwrap_or(0);
    // Each config's job (none: not a run), composed once.
    let of: Vec<_> = names.iter().map(|n| config::compose(dir, n, &[]).ok().and_then(|c| jobs::of(&c).ok())).collect();
    let src_width = of.iter().flatten().map(|j| j.source.len()).max().unwrap_or(0);
    for (name, job) in names.iter().zip(&of) {
        let Some(job) = job else {
            others.push(name.as_str());
            continue;
        };
        let about = ABOUT.iter().find(|(n, _)| n == name).map(|(_, a)| a.to_string()).unwrap_or_else(|| {
            let text = std::fs::read_to_string(config::locate(dir, format!("{name}.yaml"))).unwrap_or_default();
            let comment = text.lines().find_map(|l| l.strip_prefix('#')).map(|l| l.trim().to_string());
            comment.unwrap_or_else(|| format!("(job {})", job.name))
        });
        let source = job.source;
        lines.push(format!("  {name:width$}  {source:src_width$}  {about}"));
    }
    if !others.is_empty() {
        lines.push(format!("  (not runs: {}; see `hammerlab demos`, `hammerlab render`)", others.join(", ")));
    }
    lines.join("\n")
}

/// The runnable configs' names, for the errors that list them.
fn runnable(dir: &Path) -> Vec<String> {
    config::list_configs(dir)
        .into_iter()
        .filter(|n| config::compose(dir, n, &[]).ok().is_some_and(|c| jobs::of(&c).is_ok()))
        .collect()
}

fn run(cli: Cli, dir: &Path) -> Result<()> {
    if let Some(cmd) = cli.command {
        return dispatch(cmd, dir);
    }
    let Some(name) = cli.config else {
        let configs = runnable(dir);
        // `hammerlab off_policy`: a config name where --config was meant.
        if let Some(word) = cli.overrides.iter().find(|o| !o.contains('=') && !o.starts_with('~')) {
            let close = configs.iter().find(|c| *c == word).map(String::as_str);
            if let Some(c) = close.or_else(|| config::did_you_mean(word, configs.iter().map(String::as_str))) {
                return Err(ConfigError::new(format!("'{word}' is not an override; did you mean --config {c}?")).into());
            }
        }
        return Err(ConfigError::new(format!("no --config given; configs: {} (see --help)", configs.join(", "))).into());
    };
    if cli.sweep.multirun {
        return crate::sweep::multirun(dir, &name, &cli.overrides, &cli.sweep, cli.print_config);
    }
    let (overrides, opts) = RunOptions::split(&cli.overrides)?;
    opts.check()?;
    jobs::check_env_choice(dir, &name, &overrides)?;
    let composed = config::compose(dir, &name, &overrides)?;
    // The subcommands' configs (render, demos) have no job to validate: print them as they are.
    if cli.print_config
        && matches!(config::lookup(&composed.tree, "job"), Some(serde_yaml::Value::String(j)) if j == "render" || j == "demos")
    {
        logging::print_out(&composed.to_yaml_with_source());
        return Ok(());
    }
    // Validate (typed struct and the job's own checks) before anything is written.
    let job = jobs::of(&composed)?;
    (job.validate)(&composed)?;
    if cli.print_config {
        logging::print_out(&composed.to_yaml_with_source());
        return Ok(());
    }
    if cli.print_ranges {
        let mut text = String::new();
        for (key, interval) in jobs::ranges(&composed)? {
            // `env.hand_init[1]`: the element of the list.
            let (base, index) = match key.split_once('[') {
                Some((b, i)) => (b, i.trim_end_matches(']').parse::<usize>().ok()),
                None => (key.as_str(), None),
            };
            let value = config::lookup(&composed.tree, base)
                .map(|v| match (v, index) {
                    (serde_yaml::Value::Sequence(s), Some(i)) => s.get(i).unwrap_or(v),
                    _ => v,
                })
                .map(config::scalar_text);
            text.push_str(&format!("{key}: {interval}  (now {})\n", value.unwrap_or_else(|| "derived".into())));
        }
        logging::print_out(&text);
        return Ok(());
    }
    launch::execute(job, &composed, opts)
}

/// The subcommands besides training.
fn dispatch(cmd: Command, dir: &Path) -> Result<()> {
    match cmd {
        Command::Demos { overrides } => commands::demos(dir, &overrides),
        Command::Render { policy, overrides } => commands::render(dir, &policy, &overrides),
        Command::Bench { what, amount } => commands::bench(dir, what, amount),
        Command::Eval { run_dir, overrides } => commands::eval(&run_dir, dir, &overrides),
        Command::Resume { run_dir } => launch::resume(&run_dir, dir),
        Command::Trace { config, actions, overrides } => commands::trace(dir, &config, &actions, &overrides),
        Command::Sweep(cmd) => crate::sweep::command(cmd),
        Command::Homework(args) => crate::homework::command(dir, &args),
        Command::Summary { args } => commands::analysis("summary", &args),
        Command::Plot { args } => commands::analysis("plot", &args),
    }
}
