//! `hammerlab homework NAME`: every run a handout asks for, at the course's
//! lengths and with `seeds=N` seeds per learning setting, then a report that
//! answers it (`DIR/README.md` with its plots, see [`report`]).
//!
//! A homework is a sweep underneath ([`crate::sweep`]): one `sweep.yaml`
//! whose jobs run several configs, in `results/homework/NAME/` unless
//! `run_dir=` says otherwise, each run in `PROBLEM/SETTING/seed=N/`.
//! Rerunning the command continues it (finished runs are skipped, stopped
//! ones resume); `--launcher slurm` submits it to a cluster instead;
//! `--report-only` rewrites the report from the runs there are.
//!
//! Scheduling: every run gets `--threads-per-job` threads (the config's
//! thread keys are set to it, which changes speed, never results) and
//! `cores / threads` run side by side, the longest first by their expected
//! durations, so the cores stay busy until the last, short runs.

pub mod report;

use crate::config::ConfigError;
use crate::sweep::local::clock;
use crate::sweep::{self, Job, Launcher, LauncherKind, SlurmOptions, Status, Sweep};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// A homework: its handout and its problems.
pub struct Homework {
    pub name: &'static str,
    pub title: &'static str,
    /// Where the handout is (the course's public page or repository).
    pub handout: &'static str,
    pub parts: &'static [Part],
}

/// One problem of a handout: one config, one or more settings.
pub struct Part {
    /// Its folder in the homework directory, e.g. `problem2`.
    pub id: &'static str,
    pub title: &'static str,
    /// What the handout asks for, in a sentence or two.
    pub asks: &'static str,
    pub config: &'static str,
    /// Overrides every setting of the part shares (before its own).
    pub common: &'static [&'static str],
    pub settings: &'static [Setting],
    /// Whether each setting runs `seeds=N` times (`seed=1..N`); else once.
    pub seeded: bool,
    /// Config keys that set the run's thread count (speed only).
    pub threads: &'static [&'static str],
    /// Settings whose runs take every core, one at a time: their learner
    /// scales with threads where two one-thread runs side by side do not
    /// (measured: 10 critics with UTD 5, 40k frames, took 1319 s alone with
    /// two threads, against ~4000 s each for two one-thread runs side by side).
    pub wide: &'static [&'static str],
    pub show: Show,
}

/// One setting of a problem: its overrides and its bar.
pub struct Setting {
    /// Its folder, e.g. `critics=2,utd=1`.
    pub dir: &'static str,
    pub label: &'static str,
    pub overrides: &'static [&'static str],
    pub bar: Bar,
}

/// How a problem's runs are shown.
pub enum Show {
    /// Each run's `file`, these columns, as a table.
    Rows { file: &'static str, columns: &'static [&'static str] },
    /// Curves (mean over seeds with a band, `hammerlab plot`) of `metric`
    /// against `x` in `file`, one plot per value of `split` (a config key)
    /// or one in all; a table of final numbers per setting and seed.
    Curves { file: &'static str, x: &'static str, metric: &'static str, split: Option<&'static str> },
}

/// A course's bar for one setting, checked on every seed.
#[derive(Clone, Copy)]
pub enum Bar {
    /// No number to meet: the text says what the handout wants instead.
    None,
    /// The last evaluation's mean `metric` ≥ `level`.
    Final { level: f64 },
    /// The mean `metric` reaches `level` at an x no later than `by`.
    ReachBy { level: f64, by: f64 },
    /// At least `k` of the last `n` rows have `metric` above `level`.
    LastRows { n: usize, k: usize, level: f64 },
    /// Reaches `level` sooner (mean over seeds of the first x; never counts as
    /// after the end) than setting `than` of the same problem, or ends higher.
    Sooner { level: f64, than: &'static str },
}

/// The off-policy settings both CS224R years run: the 100k-frame bar of
/// (2 critics, UTD 1), and (10 critics, UTD 5) at 40k (2026 gives it a bar).
const CRITICS_2_UTD_1: Setting = Setting {
    dir: "critics=2,utd=1",
    label: "2 critics, UTD 1, 100k frames",
    overrides: &["agent.num_critics=2", "utd=1", "num_train_frames=100000"],
    bar: Bar::ReachBy { level: 0.9, by: 100_000.0 },
};
const CRITICS_10_UTD_5: Setting = Setting {
    dir: "critics=10,utd=5",
    label: "10 critics, UTD 5, 40k frames",
    overrides: &["agent.num_critics=10", "utd=5", "num_train_frames=40000"],
    bar: Bar::None,
};

const HOMEWORKS: &[Homework] = &[
    Homework {
        name: "csci699-hw2",
        title: "USC CSCI699 Robot Learning, Problem Set 2",
        handout: "https://github.com/USC-Lira/CSCI699_RobotLearning_HW2",
        parts: &[
            Part {
                id: "problem1",
                title: "Problem 1c: policy iteration on the 3-state MDP",
                asks: "Run policy iteration on the handout's MDP and report the optimal policy and its values; value iteration is run beside it as a check.",
                config: "policy_iteration",
                common: &[],
                settings: &[
                    Setting { dir: "policy_iteration", label: "policy iteration", overrides: &[], bar: Bar::None },
                    Setting {
                        dir: "value_iteration",
                        label: "value iteration",
                        overrides: &["method=value_iteration"],
                        bar: Bar::None,
                    },
                ],
                seeded: false,
                threads: &[],
                wide: &[],
                show: Show::Rows { file: "eval.csv", columns: &["state", "value", "action", "iterations"] },
            },
            Part {
                id: "problem2",
                title: "Problem 2: A2C on cart-pole",
                asks: "Train the notebook's actor-critic on CartPole-v0 and plot the return of every training episode; the grade asks for returns \"at least above 100 somewhat consistently\", made concrete here as at least 10 of the last 20 training episodes above 100.",
                config: "a2c",
                common: &[],
                settings: &[
                    Setting {
                        dir: "notebook",
                        label: "the notebook's settings",
                        overrides: &[],
                        bar: Bar::LastRows { n: 20, k: 10, level: 100.0 },
                    },
                    Setting {
                        dir: "tuned",
                        label: "tuned: masked bootstrap, γ 0.99, batch 256, lr 2e-3, orthogonal init",
                        overrides: &[
                            "a2c.mask_terminal=true",
                            "gamma=0.99",
                            "batch_size=256",
                            "actor_lr=0.002",
                            "critic_lr=0.002",
                            "a2c.init=orthogonal",
                        ],
                        bar: Bar::LastRows { n: 20, k: 10, level: 100.0 },
                    },
                ],
                seeded: true,
                threads: &[],
                wide: &[],
                show: Show::Curves { file: "train.csv", x: "episode", metric: "episode_reward", split: None },
            },
            Part {
                id: "problem3",
                title: "Problem 3: two custom gridworlds, DQN with sparse and shaped rewards",
                asks: "Design the two scenarios' environments, train an agent with sparse rewards, then with shaping, show that shaping accelerated learning or solved the task, and plot training metrics and success-rate curves.",
                config: "dqn",
                common: &[],
                settings: &[
                    Setting {
                        dir: "mines,sparse",
                        label: "mines, sparse",
                        overrides: &["env=gridworld_mines", "reward=sparse"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "mines,shaped",
                        label: "mines, shaped",
                        overrides: &["env=gridworld_mines", "reward=shaped"],
                        bar: Bar::Sooner { level: 0.95, than: "mines,sparse" },
                    },
                    Setting {
                        dir: "apple,sparse",
                        label: "apple, sparse",
                        overrides: &["env=gridworld_apple", "reward=sparse"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "apple,shaped",
                        label: "apple, shaped",
                        overrides: &["env=gridworld_apple", "reward=shaped"],
                        bar: Bar::Sooner { level: 0.95, than: "apple,sparse" },
                    },
                ],
                seeded: true,
                threads: &[],
                wide: &[],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: Some("env.name") },
            },
        ],
    },
    Homework {
        name: "cs224r-hw2-2026",
        title: "Stanford CS224R Deep Reinforcement Learning, Homework 2 (2026): online RL",
        handout: "https://cs224r.stanford.edu",
        parts: &[
            Part {
                id: "problem1",
                title: "Problem 1: tabular Q-learning on the 5×4 gridworld",
                asks: "Run Q-learning in the three scenarios and report the greedy path and the Q-values it learns in each.",
                config: "gridworld",
                common: &[],
                settings: &[Setting { dir: "scenarios", label: "all three scenarios", overrides: &[], bar: Bar::None }],
                seeded: false,
                threads: &[],
                wide: &[],
                show: Show::Rows {
                    file: "eval.csv",
                    columns: &["scenario", "outcome", "episode_reward", "episode_length", "trajectory"],
                },
            },
            Part {
                id: "problem2",
                title: "Problem 2: PPO with a reverse-KL penalty to the BC policy, Meta-World hammer",
                asks: "Fine-tune the behaviour-cloned policy with PPO and a reverse-KL penalty for 1M environment steps and reach at least 25 % evaluation success.",
                config: "on_policy",
                common: &[],
                settings: &[Setting {
                    dir: "ppo",
                    label: "PPO + reverse KL, the course's settings",
                    overrides: &[],
                    bar: Bar::Final { level: 0.25 },
                }],
                seeded: true,
                threads: &["eval_workers"],
                wide: &[],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: None },
            },
            Part {
                id: "problem3",
                title: "Problem 3: BC + off-policy actor-critic with a critic ensemble, Meta-World hammer",
                asks: "Reach at least 90 % evaluation success before 100k environment steps with 2 critics and UTD 1, then before 40k with 10 critics and UTD 5.",
                config: "off_policy",
                common: &[],
                settings: &[
                    CRITICS_2_UTD_1,
                    Setting { bar: Bar::ReachBy { level: 0.9, by: 40_000.0 }, ..CRITICS_10_UTD_5 },
                ],
                seeded: true,
                threads: &["agent.learner_threads", "eval_workers"],
                wide: &["critics=10,utd=5"],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: None },
            },
        ],
    },
    Homework {
        name: "cs224r-hw2-2025",
        title: "Stanford CS224R Deep Reinforcement Learning, Homework 2 (2025)",
        handout: "https://cs224r.stanford.edu",
        parts: &[
            Part {
                id: "problem1-hand",
                title: "Problem 1, part 2: predictive-sampling MPC, in-hand cube reorientation",
                asks: "Run the planner with the handout's three cost and horizon choices (2a–2c), watch and explain the behaviour each gives.",
                config: "mpc",
                common: &["save_video=true"],
                settings: &[
                    Setting {
                        dir: "2a",
                        label: "2a: w = [20, 3, 10, 0.1], horizon 2.5 s",
                        overrides: &["cost.w=[20,3,10,0.1]", "planner.horizon=2.5"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "2b",
                        label: "2b: w = [20, 3, 10, 1], horizon 0.25 s",
                        overrides: &["cost.w=[20,3,10,1]", "planner.horizon=0.25"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "2c",
                        label: "2c: w = [0, 0, 0, 1], horizon 2.5 s",
                        overrides: &["cost.w=[0,0,0,1]", "planner.horizon=2.5"],
                        bar: Bar::None,
                    },
                ],
                seeded: false,
                threads: &["planner.threads"],
                wide: &[],
                show: Show::Rows {
                    file: "eval.csv",
                    columns: &[
                        "episode_success",
                        "final_orientation_error_deg",
                        "time_in_hand",
                        "dropped",
                        "real_time_factor",
                    ],
                },
            },
            Part {
                id: "problem1-quadruped",
                title: "Problem 1, part 1: predictive-sampling MPC, quadruped cost terms (Table 1)",
                asks: "Run the quadruped with the handout's cost weights and with each term changed, and describe the gait each gives.",
                config: "mpc",
                common: &["task=quadruped", "duration=10", "save_video=true"],
                settings: &[
                    Setting {
                        dir: "default",
                        label: "w = [1, 5, 0.25, −0.25] (a clockwise circle)",
                        overrides: &["cost.w=[1,5,0.25,-0.25]"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "w0=0",
                        label: "w0 = 0",
                        overrides: &["cost.w=[0,5,0.25,-0.25]"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "w1=0",
                        label: "w1 = 0",
                        overrides: &["cost.w=[1,0,0.25,-0.25]"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "w3=+0.25",
                        label: "w3 = +0.25",
                        overrides: &["cost.w=[1,5,0.25,0.25]"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "w2,w3_doubled",
                        label: "w2, w3 doubled",
                        overrides: &["cost.w=[1,5,0.5,-0.5]"],
                        bar: Bar::None,
                    },
                    Setting {
                        dir: "w2=w3=0",
                        label: "w2 = w3 = 0",
                        overrides: &["cost.w=[1,5,0,0]"],
                        bar: Bar::None,
                    },
                ],
                seeded: false,
                threads: &["planner.threads"],
                wide: &[],
                show: Show::Rows { file: "eval.csv", columns: &["episode_success", "real_time_factor"] },
            },
            Part {
                id: "problem2",
                title: "Problem 2: BC + off-policy actor-critic, Meta-World hammer",
                asks: "Reach at least 90 % evaluation success before 100k environment steps with 2 critics and UTD 1; compare with 10 critics and UTD 5 (no number asked).",
                config: "off_policy",
                common: &[],
                settings: &[
                    CRITICS_2_UTD_1,
                    CRITICS_10_UTD_5,
                ],
                seeded: true,
                threads: &["agent.learner_threads", "eval_workers"],
                wide: &["critics=10,utd=5"],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: None },
            },
        ],
    },
    Homework {
        name: "fetch-her",
        title: "DDPG + HER on the Fetch robot (the report's FetchReach comparison and FetchPush)",
        handout: "https://arxiv.org/abs/1707.01495",
        parts: &[
            Part {
                id: "reach",
                title: "FetchReach: DDPG with and without HER",
                asks: "Compare DDPG with HER (future strategy) against DDPG alone on FetchReach, success against environment steps; the project's bar is ≥ 95 % within 10k environment steps with HER.",
                config: "her",
                common: &[],
                settings: &[
                    Setting { dir: "her", label: "DDPG + HER (future, k = 4)", overrides: &[], bar: Bar::ReachBy { level: 0.95, by: 10_000.0 } },
                    Setting { dir: "none", label: "DDPG alone", overrides: &["her.strategy=none"], bar: Bar::None },
                    Setting {
                        dir: "report",
                        label: "the report's networks and HER (her_report)",
                        overrides: &["--config=her_report"],
                        bar: Bar::None,
                    },
                ],
                seeded: true,
                threads: &["learner_threads"],
                wide: &[],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: None },
            },
            Part {
                id: "push",
                title: "FetchPush: DDPG + HER, 1M environment steps",
                asks: "Train DDPG + HER on FetchPush for 1M environment steps (baselines' 50 cycles × 200 epochs); the project's bar is ≥ 80 % evaluation success.",
                config: "her",
                common: &[],
                settings: &[Setting {
                    dir: "her",
                    label: "DDPG + HER, 1M env steps",
                    overrides: &["env=fetch_push", "n_cycles=50", "n_epochs=200"],
                    bar: Bar::Final { level: 0.8 },
                }],
                seeded: true,
                threads: &["learner_threads"],
                wide: &[],
                show: Show::Curves { file: "eval.csv", x: "frame", metric: "episode_success", split: None },
            },
        ],
    },
];

/// The homework names, for `--help` and errors.
pub fn names() -> Vec<&'static str> {
    HOMEWORKS.iter().map(|h| h.name).collect()
}

/// The homework called `name`.
pub fn find(name: &str) -> Result<&'static Homework, ConfigError> {
    HOMEWORKS.iter().find(|h| h.name == name).ok_or_else(|| {
        let prefix = names().into_iter().find(|n| n.starts_with(name) || name.starts_with(n));
        let hint = prefix
            .or_else(|| crate::config::did_you_mean(name, names().into_iter()))
            .map(|n| format!("did you mean {n}? "))
            .unwrap_or_default();
        ConfigError::new(format!("no homework '{name}'; {hint}homeworks: {}", names().join(", ")))
    })
}

/// `hammerlab homework NAME ...`
#[derive(clap::Args, Debug, Clone)]
pub struct HomeworkArgs {
    /// Which homework: cs224r-hw2-2026, cs224r-hw2-2025, csci699-hw2, fetch-her.
    pub name: String,
    /// `seeds=N` (runs per learning setting, default 3), `run_dir=DIR` (default
    /// results/homework/NAME), and `CONFIG:KEY=VALUE` to change every run of
    /// one config, e.g. `dqn:num_train_steps=6000` for a short try.
    pub overrides: Vec<String>,
    /// Write the report from the runs there are; run nothing.
    #[arg(long)]
    pub report_only: bool,
    /// Print the runs (config, overrides, folder, expected time) and exit.
    #[arg(long)]
    pub plan: bool,
    /// Where the runs go: `local` (child processes, default) or `slurm` (an sbatch array).
    #[arg(long, value_enum)]
    pub launcher: Option<LauncherKind>,
    /// Runs at a time (local: default cores / threads-per-job; slurm: the array's `%N` throttle).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads per run (its thread keys and candle's), default 1.
    #[arg(long)]
    pub threads_per_job: Option<usize>,
    /// SLURM partition (sbatch --partition).
    #[arg(long)]
    pub slurm_partition: Option<String>,
    /// SLURM time limit per run, e.g. `2:00:00` (sbatch --time).
    #[arg(long)]
    pub slurm_time: Option<String>,
    /// Any other sbatch option (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
}

/// The parsed words after the name.
#[derive(Debug, Default)]
pub struct Options {
    pub seeds: usize,
    pub run_dir: Option<PathBuf>,
    /// (config, `KEY=VALUE`)
    pub per_config: Vec<(String, String)>,
}

impl Options {
    pub fn parse(hw: &Homework, words: &[String]) -> Result<Options, ConfigError> {
        let mut o = Options { seeds: 3, ..Default::default() };
        for w in words {
            if let Some(v) = w.strip_prefix("seeds=") {
                o.seeds = v
                    .parse::<usize>()
                    .ok()
                    .filter(|&n| (1..=100).contains(&n))
                    .ok_or_else(|| ConfigError::new(format!("seeds={v}: a whole number from 1 to 100")))?;
            } else if let Some(v) = w.strip_prefix("run_dir=") {
                o.run_dir = Some(PathBuf::from(v));
            } else if let Some((config, kv)) = w.split_once(':').filter(|(c, kv)| !c.contains('=') && kv.contains('=')) {
                if !hw.parts.iter().any(|p| p.config == config) {
                    let configs: Vec<&str> = hw.parts.iter().map(|p| p.config).collect();
                    return Err(ConfigError::new(format!(
                        "'{w}': {} runs no '{config}' (its configs: {})",
                        hw.name,
                        configs.join(", ")
                    )));
                }
                o.per_config.push((config.to_string(), kv.to_string()));
            } else {
                return Err(ConfigError::new(format!(
                    "'{w}' is not a homework option: seeds=N, run_dir=DIR or CONFIG:KEY=VALUE"
                )));
            }
        }
        Ok(o)
    }
}

/// One run of a homework's plan.
#[derive(Debug, Clone)]
pub struct Planned {
    pub part: usize,
    pub setting: usize,
    pub seed: Option<usize>,
    pub config: String,
    pub overrides: Vec<String>,
    /// Relative to the homework directory.
    pub run_dir: String,
    pub threads: usize,
}

/// Every run of `hw`: its settings × seeds, the options' overrides applied.
pub fn plan(hw: &Homework, o: &Options, threads: usize, wide: usize) -> Vec<Planned> {
    let mut out = Vec::new();
    for (pi, part) in hw.parts.iter().enumerate() {
        for (si, setting) in part.settings.iter().enumerate() {
            let seeds: Vec<Option<usize>> =
                if part.seeded { (1..=o.seeds).map(Some).collect() } else { vec![None] };
            for seed in seeds {
                // `--config=NAME` among a setting's overrides: that config instead of the part's.
                let config = setting
                    .overrides
                    .iter()
                    .find_map(|w| w.strip_prefix("--config="))
                    .unwrap_or(part.config)
                    .to_string();
                let mut overrides: Vec<String> = part
                    .common
                    .iter()
                    .chain(setting.overrides)
                    .filter(|w| !w.starts_with("--config="))
                    .map(|s| s.to_string())
                    .collect();
                let threads = if part.wide.contains(&setting.dir) { wide } else { threads };
                overrides.extend(part.threads.iter().map(|k| format!("{k}={threads}")));
                if let Some(s) = seed {
                    overrides.push(format!("seed={s}"));
                }
                for (c, kv) in &o.per_config {
                    if *c == part.config {
                        let key = kv.split('=').next().unwrap_or_default();
                        overrides.retain(|w| w.split('=').next() != Some(key));
                        overrides.push(kv.clone());
                    }
                }
                let run_dir = match seed {
                    Some(s) => format!("{}/{}/seed={s}", part.id, setting.dir),
                    None => format!("{}/{}", part.id, setting.dir),
                };
                out.push(Planned { part: pi, setting: si, seed, config, overrides, run_dir, threads });
            }
        }
    }
    out
}

/// `hammerlab homework NAME [seeds=N] [run_dir=DIR] [CONFIG:KEY=VALUE...]`.
pub fn command(cfgs: &Path, args: &HomeworkArgs) -> Result<()> {
    let hw = find(&args.name)?;
    let opts = Options::parse(hw, &args.overrides)?;
    let threads = args.threads_per_job.unwrap_or(1).max(1);
    // The wide runs take every core (at least the per-run threads).
    let planned = plan(hw, &opts, threads, cores().max(threads));
    let dir = opts.run_dir.clone().unwrap_or_else(|| Path::new("results").join("homework").join(hw.name));
    let dir = std::path::absolute(&dir).with_context(|| format!("bad homework directory {}", dir.display()))?;

    // Every run composed and validated before anything starts (exit 2, nothing written).
    let labelled = planned.iter().map(|p| (format!("{} ({})", p.run_dir, p.config), p.config.clone(), &p.overrides[..]));
    let (_, expected) = sweep::validate_jobs(cfgs, labelled)?;
    let jobs: Vec<Job> = planned
        .iter()
        .zip(expected)
        .map(|(p, expected_s)| Job {
            index: 0,
            overrides: p.overrides.clone(),
            run_dir: p.run_dir.clone(),
            status: Status::Pending,
            exit_code: None,
            slurm_job: None,
            config: Some(p.config.clone()),
            expected_s,
            threads: (p.threads != threads).then_some(p.threads),
            wall_s: None,
        })
        .collect();
    // The longest first: the short runs fill the cores at the end.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| {
        let (ea, eb) = (jobs[a].expected_s.unwrap_or(0.0), jobs[b].expected_s.unwrap_or(0.0));
        eb.total_cmp(&ea).then(a.cmp(&b))
    });
    let mut jobs: Vec<Job> = order.into_iter().map(|i| jobs[i].clone()).collect();
    for (i, j) in jobs.iter_mut().enumerate() {
        j.index = i;
    }

    if args.plan {
        // Into a closed pipe (`--plan | head`) the listing just ends.
        let (mut text, mut total) = (String::new(), 0.0);
        for j in &jobs {
            // A run that takes every core counts its time for all of them.
            let share = j.threads.unwrap_or(threads) as f64 / threads as f64;
            total += j.expected_s.unwrap_or(0.0) * share;
            text.push_str(&format!(
                "{:>3} {:<40} --config {} {}  ({}{})\n",
                j.index,
                j.run_dir,
                j.config.as_deref().unwrap_or(""),
                j.overrides.join(" "),
                j.expected_s.map(clock).unwrap_or_else(|| "seconds".into()),
                j.threads.map(|t| format!(", alone on {t} threads")).unwrap_or_default()
            ));
        }
        let parallel = args.jobs.unwrap_or_else(|| cores() / threads).max(1);
        text.push_str(&format!(
            "{}: {} runs, ~{} of work, ~{} with {parallel} at a time (expected times: measured rates on 2 cores)\n",
            hw.name,
            jobs.len(),
            clock(total),
            clock(total / parallel as f64)
        ));
        crate::logging::print_out(&text);
        return Ok(());
    }
    if args.report_only {
        let sweep = Sweep::load(&dir)?;
        let path = report::write(hw, &dir, &sweep)?;
        println!("homework {}: report in {}", hw.name, path.display());
        return Ok(());
    }
    // The report needs `hammerlab plot`: say so now, not after hours of runs.
    report::analysis_binary()?;

    let kind = args.launcher.unwrap_or_default();
    let slurm = (kind == LauncherKind::Slurm).then(|| SlurmOptions {
        partition: args.slurm_partition.clone(),
        time: args.slurm_time.clone(),
        cpus_per_task: None,
        mem: None,
        sbatch_args: args.sbatch_arg.clone(),
        job_ids: Vec::new(),
    });
    let cwd = std::env::current_dir().context("no current directory")?;
    let mut sweep = Sweep {
        config: format!("homework:{}", hw.name),
        cwd,
        cfgs: std::path::absolute(cfgs).unwrap_or_else(|_| cfgs.to_path_buf()),
        created: crate::logging::timestamp(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
        overrides: args.overrides.clone(),
        launcher: Launcher { kind, jobs: args.jobs, threads_per_job: threads, slurm },
        jobs,
    };
    if dir.join(sweep::SWEEP_FILE).is_file() {
        // The same homework again: keep its record (statuses, SLURM ids), run what is not done.
        let old = Sweep::load(&dir)?;
        let key = |s: &Sweep| {
            let mut k: Vec<(String, String)> =
                s.jobs.iter().map(|j| (j.run_dir.clone(), s.config_of(j).to_string())).collect();
            k.sort();
            k
        };
        if old.config != sweep.config || key(&old) != key(&sweep) {
            return Err(ConfigError::new(format!(
                "{} holds another homework or other runs ({} of '{}'); choose another run_dir=",
                dir.display(),
                crate::logging::count(old.jobs.len(), "run"),
                old.config
            ))
            .into());
        }
        // This command's overrides (thread counts, CONFIG:KEY=VALUE) and launcher win.
        let mut launcher = sweep.launcher.clone();
        if let (Some(new), Some(prev)) = (launcher.slurm.as_mut(), old.launcher.slurm.as_ref()) {
            new.job_ids = prev.job_ids.clone();
        }
        let mut jobs = sweep.jobs.clone();
        for j in &mut jobs {
            if let Some(o) = old.jobs.iter().find(|o| o.run_dir == j.run_dir) {
                j.status = o.status;
                j.exit_code = o.exit_code;
                j.slurm_job = o.slurm_job.clone();
                j.wall_s = o.wall_s;
                j.expected_s = j.expected_s.or(o.expected_s);
            }
        }
        sweep = Sweep { launcher, jobs, created: old.created, ..sweep };
    } else if dir.read_dir().is_ok_and(|mut d| d.next().is_some()) {
        return Err(ConfigError::new(format!("{} exists and is not a homework directory", dir.display())).into());
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    println!("homework {}: {} ({}), in {}", hw.name, hw.title, crate::logging::count(sweep.jobs.len(), "run"), dir.display());
    let started = std::time::Instant::now();
    let ran = sweep::launch(&mut sweep, &dir);
    if kind == LauncherKind::Local {
        report::add_session(&dir, started.elapsed().as_secs_f64(), sweep.launcher.threads_per_job, &sweep)?;
    }
    // A report of what there is, also after a failed or stopped run.
    if kind == LauncherKind::Local && !crate::logging::interrupted() {
        let path = report::write(hw, &dir, &Sweep::load(&dir)?)?;
        println!("homework {}: report in {}", hw.name, path.display());
    } else if kind == LauncherKind::Slurm {
        println!(
            "homework {}: when the jobs are done, `hammerlab homework {} --report-only run_dir={}` writes the report",
            hw.name,
            hw.name,
            dir.display()
        );
    }
    ran
}

fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}
