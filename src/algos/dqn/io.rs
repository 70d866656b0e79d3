//! What the `dqn` job writes and reads besides its loop: its CSV rows, the
//! greedy evaluation on the fixed layouts (shared with the tabular job), the
//! checkpoint's `eval` and `render --policy`, the greedy episode as text, and
//! `trace`.

use super::{Agent, DqnConfig};
use crate::envs::gridworlds::{GridEnv, GridEnvConfig, RewardMode};
use crate::error::ConfigError;
use crate::logging::Mean;
use crate::seeding::derive;
use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

crate::csv_row! {
    /// `train.csv`: one row per training episode.
    pub struct TrainRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub episode_reward: f64,
        pub episode_length: usize,
        pub success: bool,
        /// Scenario B: steps onto a mine.
        pub mines_visited: Option<f64>,
        pub epsilon: f64,
        pub total_time: f64,
    }
}

crate::csv_row! {
    /// `eval.csv`: greedy episodes on the fixed evaluation layouts, means.
    pub struct EvalRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub episode_reward: f64,
        pub episode_success: f64,
        pub episode_length: f64,
        /// Scenario B: mines visited, and those on the mine-blind shortest path.
        pub mines_visited: Option<f64>,
        pub baseline_mines: Option<f64>,
        /// The run's wall time so far, s (as `train.csv`'s `total_time`).
        pub total_time: f64,
        /// Seconds this evaluation took.
        pub eval_time: f64,
    }
}

crate::csv_row! {
    /// `learner.csv`: means since the last row.
    #[derive(Default)]
    pub struct LearnerRow {
        pub frame: u64,
        pub step: u64,
        pub loss: Mean,
        pub q_mean: Mean,
    }
}

/// Greedy episodes of `policy` on the `n` evaluation layouts of `seed`: the
/// `eval.csv` row for env step `step` (`episode` training episodes so far).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_policy(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    (step, episode, elapsed): (u64, u64, f64),
    mut policy: impl FnMut(&[f32]) -> Result<usize>,
) -> Result<EvalRow> {
    let t0 = std::time::Instant::now();
    let (mut ret, mut succ, mut len, mut mines, mut base) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let e = eval_episode(env_cfg, reward, gamma, seed, k, &mut policy, &mut |_: &GridEnv| Ok(()))?;
        ret += e.reward;
        succ += f64::from(u8::from(e.success));
        len += e.length as f64;
        mines += e.mines;
        base += e.baseline_mines;
    }
    let nf = n as f64;
    let b = matches!(env_cfg, GridEnvConfig::GridworldMines(_));
    Ok(EvalRow {
        frame: step,
        step,
        episode,
        episode_reward: ret / nf,
        episode_success: succ / nf,
        episode_length: len / nf,
        mines_visited: b.then_some(mines / nf),
        baseline_mines: b.then_some(base / nf),
        total_time: elapsed + t0.elapsed().as_secs_f64(),
        eval_time: t0.elapsed().as_secs_f64(),
    })
}

/// One evaluation episode, on layout `k` of the evaluation stream.
pub struct EvalEpisode {
    pub reward: f64,
    pub success: bool,
    pub length: usize,
    pub mines: f64,
    pub baseline_mines: f64,
}

/// Evaluation episode `k` (its layout from `derive(seed, "eval", k)`) under `policy`.
pub fn eval_episode(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    k: usize,
    policy: &mut impl FnMut(&[f32]) -> Result<usize>,
    frame: &mut impl FnMut(&GridEnv) -> Result<()>,
) -> Result<EvalEpisode> {
    let mut env = GridEnv::new(env_cfg, reward, gamma, derive(seed, "eval", k as u64));
    let mut obs = env.reset();
    frame(&env)?;
    let mut e = EvalEpisode { reward: 0.0, success: false, length: 0, mines: 0.0, baseline_mines: 0.0 };
    if let GridEnv::Mines(m) = &env {
        e.baseline_mines = m.baseline_mines() as f64;
    }
    loop {
        let out = env.step(policy(&obs)?)?;
        frame(&env)?;
        e.reward += out.reward;
        e.mines += f64::from(u8::from(out.mine));
        obs = out.obs;
        if out.terminated || out.truncated {
            e.success = out.terminated;
            e.length = env.t();
            return Ok(e);
        }
    }
}

/// The checkpoint, written at every evaluation: the online Q-network.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

/// `hammerlab eval` of a dqn run: its checkpoint's greedy policy on the
/// `num_eval_episodes` evaluation layouts, ties broken on the stream of the
/// run's last evaluation (so a finished run's re-evaluation repeats it).
pub fn eval_checkpoint(cfg: &DqnConfig, dir: &std::path::Path) -> Result<crate::harness::evaluate::EvalResult> {
    let policy = checkpoint_policy(cfg, dir)?;
    eval_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, cfg.num_eval_episodes, policy)
}

/// The checkpoint's greedy policy, ties on the stream of the run's last evaluation.
fn checkpoint_policy(cfg: &DqnConfig, dir: &std::path::Path) -> Result<impl FnMut(&[f32]) -> Result<usize>> {
    let mut agent = Agent::new(cfg)?;
    agent.load(&dir.join(CHECKPOINT))?;
    let mut ties = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "eval_ties", cfg.num_train_steps));
    Ok(move |o: &[f32]| agent.greedy(o, &mut ties))
}

/// Evaluation episodes 0..n under `policy`, one [`EpisodeStats`] each, every
/// state passed to `frame` (the reset's and one per step).
///
/// [`EpisodeStats`]: crate::harness::evaluate::EpisodeStats
fn episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    mut policy: impl FnMut(&[f32]) -> Result<usize>,
    frame: &mut impl FnMut(&GridEnv) -> Result<()>,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    (0..n)
        .map(|k| {
            let e = eval_episode(env_cfg, reward, gamma, seed, k, &mut policy, frame)?;
            Ok(crate::harness::evaluate::EpisodeStats { reward: e.reward, success: e.success, length: e.length })
        })
        .collect()
}

/// Evaluation episodes 0..n under `policy` (`hammerlab eval` of the gridworld jobs).
pub fn eval_episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    policy: impl FnMut(&[f32]) -> Result<usize>,
) -> Result<crate::harness::evaluate::EvalResult> {
    let stats = episodes(env_cfg, reward, gamma, seed, n, policy, &mut |_: &GridEnv| Ok(()))?;
    Ok(crate::harness::evaluate::EvalResult::of(stats))
}

/// The same episodes filmed one after another into one MP4 at `out`
/// (`hammerlab render` of the gridworld jobs), [`crate::envs::picture::FPS`] frames a second.
pub fn film_episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    policy: impl FnMut(&[f32]) -> Result<usize>,
    out: &std::path::Path,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    let (_, w, h) = GridEnv::new(env_cfg, reward, gamma, 0).render_rgb();
    let mut video = crate::sim::video::VideoWriter::new(out, w, h, crate::envs::picture::FPS)?;
    let stats =
        episodes(env_cfg, reward, gamma, seed, n, policy, &mut |env: &GridEnv| video.push(&env.render_rgb().0))?;
    video.finish()?;
    Ok(stats)
}

/// `hammerlab render --policy RUN_DIR` of a dqn run: the checkpoint's greedy
/// policy on the first evaluation layouts, ties as `hammerlab eval`'s.
pub fn render_checkpoint(
    cfg: &DqnConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    film.own_view("dqn", "a picture of the grid")?;
    let policy = checkpoint_policy(cfg, dir)?;
    film_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, film.episodes, policy, &film.out)
}

/// A greedy episode on evaluation layout 0, as text frames.
pub fn greedy_episode_text(agent: &Agent, cfg: &DqnConfig) -> Result<String> {
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, derive(cfg.seed, "eval", 0));
    let mut ties = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "greedy_episode_ties", 0));
    let mut obs = env.reset();
    let mut out = format!("step 0\n{}", env.render_text());
    let names: &[&str] = match cfg.env {
        GridEnvConfig::GridworldApple(_) => &["left", "right", "down", "up", "use"],
        GridEnvConfig::GridworldMines(_) => &["left", "right", "down", "up"],
    };
    loop {
        let a = agent.greedy(&obs, &mut ties)?;
        let s = env.step(a)?;
        let end = if s.terminated {
            " (done)"
        } else if s.truncated {
            " (time limit)"
        } else {
            ""
        };
        let mine = if s.mine { ", on a mine" } else { "" };
        out.push_str(&format!(
            "step {}: {}, reward {:.3}{mine}{end}\n{}",
            env.t(),
            names[a],
            s.reward,
            env.render_text()
        ));
        obs = s.obs;
        if s.terminated || s.truncated {
            return Ok(out);
        }
    }
}

/// `hammerlab trace` for the gridworlds: one CSV row per action (an integer)
/// on stdout, the grid after each step on stderr.
pub fn trace(cfg: &DqnConfig, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    use crate::logging::out_line;
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, cfg.seed);
    env.reset();
    let (_, num_actions) = cfg.env.dims();
    // stdout is the CSV alone; the grid after each step goes to stderr.
    let picture = |text: String| {
        use std::io::Write;
        let _ = std::io::stderr().lock().write_all(text.as_bytes());
    };
    out_line("step,reward,terminated,truncated,mine")?;
    picture(format!("step 0\n{}", env.render_text()));
    for (line, a) in actions {
        let action = match a.as_slice() {
            [v] if v.fract() == 0.0 && *v >= 0.0 && (*v as usize) < num_actions => *v as usize,
            _ => {
                let msg = format!("actions line {line}: {a:?} is not an action of this gridworld (0..{num_actions})");
                return Err(ConfigError::new(msg).into());
            }
        };
        let s = env.step(action)?;
        out_line(&format!(
            "{},{:?},{},{},{}",
            env.t(),
            s.reward,
            u8::from(s.terminated),
            u8::from(s.truncated),
            u8::from(s.mine)
        ))?;
        picture(format!("step {}\n{}", env.t(), env.render_text()));
        if s.terminated || s.truncated {
            break;
        }
    }
    Ok(())
}

/// The evaluation at env step `step` (`at`: step, training episodes, seconds so
/// far): greedy episodes on the fixed layouts, ties from a stream of their own
/// (per evaluation, as the tabular job's: training never sees it), the
/// `eval.csv` row, the checkpoint, a `log.txt` line. Returns the success rate.
pub(super) fn evaluate_and_save(
    agent: &Agent,
    cfg: &DqnConfig,
    run: &mut crate::logging::RunDir,
    eval: &mut crate::logging::CsvLog,
    at: (u64, u64, f64),
) -> Result<f64> {
    let (n, seed, step) = (cfg.num_eval_episodes, cfg.seed, at.0);
    let mut ties = ChaCha8Rng::seed_from_u64(derive(seed, "eval_ties", step));
    let row = evaluate_policy(&cfg.env, cfg.reward, cfg.gamma, seed, n, at, |o| agent.greedy(o, &mut ties))?;
    eval.write(&row)?;
    agent.save(&run.file(CHECKPOINT))?;
    let (s, r, l) = (row.episode_success, row.episode_reward, row.episode_length);
    run.note(&format!("eval step {step}: success {s:.3} return {r:.3} length {l:.1}"))?;
    Ok(s)
}
