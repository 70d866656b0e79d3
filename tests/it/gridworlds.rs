//! The CSCI699 Problem 3 gridworlds' rules and the DQN's TD target.

use crate::common::{bin, tmp};
use candle_core::{Device, Tensor};
use hammerlab::algos::dqn::{huber, Agent, DqnBatch, DqnConfig};
use hammerlab::config::compose;
use hammerlab::envs::gridworlds::{
    mine_count_range, AppleConfig, AppleShaping, GridEnv, GridEnvConfig, MinesConfig, MinesShaping, RewardMode, Stage,
    View,
};
use hammerlab::nets::Grad;
use std::path::Path;

fn mines(n: usize, shaping: MinesShaping) -> GridEnvConfig {
    GridEnvConfig::GridworldMines(MinesConfig { size: n, max_steps: 50, view: View::Egocentric, shaping })
}

fn no_mine_shaping() -> MinesShaping {
    MinesShaping { distance: 0.0, step_penalty: 0.0, mine_penalty: 0.0 }
}

#[test]
fn mine_counts_follow_the_handout_and_mines_avoid_start_and_goal() {
    assert_eq!(mine_count_range(4), (1, 1));
    assert_eq!(mine_count_range(8), (1, 2));
    assert_eq!(mine_count_range(9), (2, 2), "⌈9/8⌉ = 2, ⌊9/4⌋ = 2");
    assert_eq!(mine_count_range(12), (2, 3));
    assert_eq!(mine_count_range(16), (2, 4));
    for n in [4, 8, 9, 12, 16] {
        let (lo, hi) = mine_count_range(n);
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..300 {
            let mut env = GridEnv::new(&mines(n, no_mine_shaping()), RewardMode::Sparse, 0.99, seed);
            env.reset();
            let GridEnv::Mines(w) = &env else { unreachable!() };
            let k = w.mines.len();
            assert!((lo..=hi).contains(&k), "N={n}: K={k}");
            seen.insert(k);
            assert_eq!(w.agent, (0, 0));
            assert_ne!(w.goal, (0, 0));
            assert!(!w.mines.contains(&w.goal) && !w.mines.contains(&(0, 0)));
            let distinct: std::collections::BTreeSet<_> = w.mines.iter().collect();
            assert_eq!(distinct.len(), k, "mines on distinct cells");
        }
        assert_eq!(seen.len(), hi - lo + 1, "N={n}: every K in range occurs");
    }
}

#[test]
fn mines_count_and_do_not_end_the_episode() {
    let mut env = GridEnv::new(&mines(8, no_mine_shaping()), RewardMode::Sparse, 0.99, 3);
    env.reset();
    let GridEnv::Mines(w) = &mut env else { unreachable!() };
    (w.goal, w.mines) = ((3, 0), vec![(1, 0)]);
    let s = env.step(1).unwrap();
    assert!(s.mine && !s.terminated && s.reward == 0.0);
    let s = env.step(1).unwrap();
    assert!(!s.mine && !s.terminated);
    let s = env.step(1).unwrap();
    assert!(s.terminated && s.reward == 1.0, "the goal ends it with the sparse reward");
    assert!(env.step(0).is_err(), "no step after the end");
}

/// The mines world's time limit: `max_steps` steps truncate an episode that
/// has not reached the goal (steps counted one each), and reaching the goal on
/// the last allowed step terminates it without truncating.
#[test]
fn the_mines_time_limit_truncates_and_the_goal_on_the_last_step_terminates() {
    // An 8 × 8 mines world of `max_steps`, the agent at (0, 0), the goal 4 cells right.
    let placed = |max_steps: usize| {
        let shaping = no_mine_shaping();
        let cfg = GridEnvConfig::GridworldMines(MinesConfig { size: 8, max_steps, view: View::Egocentric, shaping });
        let mut env = GridEnv::new(&cfg, RewardMode::Sparse, 0.99, 3);
        env.reset();
        let GridEnv::Mines(w) = &mut env else { unreachable!() };
        (w.agent, w.goal, w.mines) = ((0, 0), (4, 0), vec![(7, 7)]);
        env
    };
    let mut env = placed(5);
    for k in 1..=5 {
        let s = env.step(if k % 2 == 1 { 1 } else { 0 }).unwrap();
        assert_eq!(env.t(), k, "one step counted per step");
        assert_eq!((s.terminated, s.truncated), (false, k == 5), "step {k}");
    }
    assert!(env.step(0).is_err(), "no step after the time limit");
    let mut env = placed(4);
    let outs: Vec<_> = (0..4).map(|_| env.step(1).unwrap()).collect();
    assert!(outs[..3].iter().all(|s| !s.terminated && !s.truncated));
    assert!(outs[3].terminated && !outs[3].truncated, "the goal on the last step");
}

#[test]
fn distance_shaping_is_potential_based() {
    // γ = 1, only the distance term: the shaping sums to −Φ(s₀) over any
    // episode that reaches the goal, whatever the path.
    let shaping = MinesShaping { distance: 0.5, step_penalty: 0.0, mine_penalty: 0.0 };
    for path in [vec![1, 1, 1, 3, 3], vec![3, 1, 0, 1, 3, 1, 3, 1, 2]] {
        let mut env = GridEnv::new(&mines(8, shaping.clone()), RewardMode::Shaped, 1.0, 1);
        env.reset();
        let GridEnv::Mines(w) = &mut env else { unreachable!() };
        (w.goal, w.mines) = ((3, 2), vec![(7, 7)]);
        let total: f64 = path.iter().map(|&a| env.step(a).unwrap().reward).sum();
        let phi0 = -0.5 * 5.0 / 16.0;
        assert!((total - (1.0 - phi0)).abs() < 1e-12, "{path:?}: {total}");
    }
}

fn apple(max_steps: usize) -> GridEnvConfig {
    let shaping = AppleShaping { subtask: 0.2, distance: 0.0, step_penalty: 0.0 };
    GridEnvConfig::GridworldApple(AppleConfig { size: 6, max_steps, view: View::Absolute, shaping })
}

#[test]
fn the_apple_is_cut_then_carried_then_placed() {
    let mut env = GridEnv::new(&apple(100), RewardMode::Sparse, 0.99, 0);
    env.reset();
    let GridEnv::Apple(w) = &mut env else { unreachable!() };
    (w.apple, w.plate) = ((2, 0), (0, 1));
    // `use` on the plate before anything is cut does nothing.
    assert!(env.step(3).unwrap().reward == 0.0);
    let s = env.step(4).unwrap();
    assert!(!s.terminated);
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert_eq!(w.stage, Stage::Whole);
    for a in [2, 1, 1] {
        env.step(a).unwrap();
    }
    env.step(4).unwrap(); // cut
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert_eq!(w.stage, Stage::Cut);
    // Away from the slices `use` does nothing; on them it picks them up.
    env.step(0).unwrap();
    env.step(4).unwrap();
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert_eq!(w.stage, Stage::Cut);
    env.step(1).unwrap();
    env.step(4).unwrap();
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert_eq!(w.stage, Stage::Carried);
    for a in [0, 0, 3] {
        assert!(!env.step(a).unwrap().terminated);
    }
    let s = env.step(4).unwrap();
    assert!(s.terminated && !s.truncated && s.reward == 1.0, "placed: done, rewarded");
}

/// Actions 0–3 move one cell (x − 1, x + 1, y − 1, y + 1); at a wall the
/// agent stays, on all four sides.
#[test]
fn moves_are_one_cell_and_the_walls_stop_them() {
    let mut env = GridEnv::new(&apple(100), RewardMode::Sparse, 0.99, 0);
    env.reset();
    let agent = |env: &GridEnv| match env {
        GridEnv::Apple(w) => w.agent,
        _ => unreachable!(),
    };
    let put = |env: &mut GridEnv, p: (usize, usize)| {
        let GridEnv::Apple(w) = env else { unreachable!() };
        // The apple and the plate out of the way of the moves below.
        (w.agent, w.apple, w.plate) = (p, (4, 4), (1, 4));
    };
    for (from, action, to) in [
        ((2, 2), 0, (1, 2)),
        ((2, 2), 1, (3, 2)),
        ((2, 2), 2, (2, 1)),
        ((2, 2), 3, (2, 3)),
        ((0, 0), 0, (0, 0)),
        ((0, 0), 2, (0, 0)),
        ((5, 5), 1, (5, 5)),
        ((5, 5), 3, (5, 5)),
        ((5, 0), 1, (5, 0)),
        ((0, 5), 3, (0, 5)),
    ] {
        put(&mut env, from);
        env.step(action).unwrap();
        assert_eq!(agent(&env), to, "action {action} from {from:?}");
    }
}

#[test]
fn the_time_limit_truncates() {
    let mut env = GridEnv::new(&apple(7), RewardMode::Sparse, 0.99, 0);
    env.reset();
    let mut last = None;
    for _ in 0..7 {
        last = Some(env.step(0).unwrap());
    }
    let last = last.unwrap();
    assert!(last.truncated && !last.terminated);
    assert!(env.step(0).is_err());
    assert!(GridEnv::new(&apple(7), RewardMode::Sparse, 0.99, 0).step(9).is_err());
}

fn dqn_config(overrides: &[&str]) -> DqnConfig {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs"), "dqn", &o).unwrap().typed().unwrap()
}

fn vals(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

#[test]
fn td_targets_plain_and_double_by_hand() {
    for double in [false, true] {
        let flag = format!("double_dqn={double}");
        let cfg = dqn_config(&["env.size=4", "hidden_dim=16", "gamma=0.9", &flag]);
        let mut agent = Agent::new(&cfg).unwrap();
        let mut env = GridEnv::new(&cfg.env, RewardMode::Sparse, 0.9, 2);
        let (mut obs, mut next) = (Vec::new(), Vec::new());
        let mut o = env.reset();
        for k in 0..8 {
            let s = env.step(k % 4).unwrap();
            obs.extend_from_slice(&o);
            next.extend_from_slice(&s.obs);
            o = if s.terminated || s.truncated { env.reset() } else { s.obs };
        }
        let d = obs.len() / 8;
        let batch = DqnBatch {
            obs: Tensor::from_vec(obs, (8, d), &Device::Cpu).unwrap(),
            act: Tensor::from_vec((0..8u32).map(|k| k % 4).collect::<Vec<_>>(), (8, 1), &Device::Cpu).unwrap(),
            rew: Tensor::from_vec((0..8).map(|k| k as f32 * 0.25 - 1.0).collect::<Vec<_>>(), (8, 1), &Device::Cpu)
                .unwrap(),
            next_obs: Tensor::from_vec(next, (8, d), &Device::Cpu).unwrap(),
            terminal: Tensor::from_vec(vec![0f32, 1., 0., 0., 1., 0., 0., 0.], (8, 1), &Device::Cpu).unwrap(),
        };
        // The online net moves, the target stays: the two differ.
        for _ in 0..30 {
            agent.update(&batch).unwrap();
        }
        let y = vals(&agent.td_target(&batch).unwrap());
        let qn: Vec<Vec<f32>> = agent.q.forward(&batch.next_obs, Grad::Frozen).unwrap().to_vec2().unwrap();
        let qt: Vec<Vec<f32>> = agent.target.forward(&batch.next_obs, Grad::Frozen).unwrap().to_vec2().unwrap();
        let (r, t) = (vals(&batch.rew), vals(&batch.terminal));
        let argmax = |v: &Vec<f32>| (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        let mut differs = 0;
        for k in 0..8 {
            let next_q = if double { qt[k][argmax(&qn[k])] } else { qt[k].iter().copied().fold(f32::MIN, f32::max) };
            let want = r[k] + 0.9 * (1.0 - t[k]) * next_q;
            assert!((y[k] - want).abs() < 1e-5, "double={double} row {k}: {} vs {want}", y[k]);
            let other = if double { qt[k].iter().copied().fold(f32::MIN, f32::max) } else { qt[k][argmax(&qn[k])] };
            differs += usize::from((other - next_q).abs() > 1e-6 && t[k] == 0.0);
        }
        assert!(differs > 0, "double={double}: the two rules give the same targets on this batch");
    }
    let x = Tensor::new(&[-3.0f32, -1.0, -0.5, 0.0, 0.5, 2.0], &Device::Cpu).unwrap();
    assert_eq!(vals(&huber(&x).unwrap()), vec![2.5, 0.5, 0.125, 0.0, 0.125, 1.5]);
}

#[test]
fn a_short_dqn_run_and_its_checks() {
    let dir = tmp("dqn");
    let out = bin()
        .args(["--config", "dqn", "env=gridworld_apple", "reward=shaped", "num_train_steps=600", "learning_starts=100"])
        .args(["eval_every=300", "num_eval_episodes=3", "log_every=200", "buffer_size=500"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 1 + 3, "evaluations at 0, 300, 600");
    assert_eq!(std::fs::read_to_string(dir.join("learner.csv")).unwrap().lines().count(), 1 + 3);
    let greedy = std::fs::read_to_string(dir.join("greedy_episode.txt")).unwrap();
    assert!(greedy.starts_with("step 0\n") && greedy.contains('@'), "{greedy}");
    for (bad, key) in [
        ("env.size=3", "env.size"),
        ("reward=dense", "reward"),
        ("target_tau=0", "target_tau"),
        ("epsilon_end=2", "epsilon_end"),
    ] {
        let d = tmp("dqn-bad");
        let out = bin().args(["--config", "dqn", bad]).arg(format!("run_dir={}", d.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains(key) && err.trim().lines().count() == 1, "{bad}: {err}");
        assert!(!d.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn egocentric_planes_put_the_agent_in_the_centre() {
    let mut env = GridEnv::new(&mines(4, no_mine_shaping()), RewardMode::Sparse, 0.99, 0);
    env.reset();
    let GridEnv::Mines(w) = &mut env else { unreachable!() };
    (w.goal, w.mines) = ((3, 3), vec![(2, 0)]);
    let obs = env.step(1).unwrap().obs; // agent now at (1, 0)
    let side = 7; // 2N − 1
    assert_eq!(obs.len(), 3 * side * side);
    let at = |plane: usize, i: usize, j: usize| obs[plane * side * side + j * side + i];
    // Outside: everything below the agent's row and left of column −1.
    assert_eq!(at(0, 3, 2), 1.0, "the row below the agent is outside");
    assert_eq!(at(0, 1, 3), 1.0, "two cells left of x = 1 is outside");
    assert_eq!(at(0, 2, 3), 0.0, "x = 0 is inside");
    assert_eq!(at(0, 6, 6), 1.0, "x = 4 is outside");
    // Goal at (3, 3): 2 right, 3 up of the agent; the mine at (2, 0): 1 right.
    assert_eq!(at(1, 5, 6), 1.0);
    assert_eq!(at(2, 4, 3), 1.0);
    assert_eq!(obs.iter().skip(side * side).filter(|&&v| v == 1.0).count(), 2);
}

#[test]
fn tabular_q_learning_runs_as_the_comparison_row() {
    let dir = tmp("tabular");
    let out = bin()
        .args([
            "--config",
            "tabular",
            "reward=shaped",
            "num_train_steps=3000",
            "eval_every=1000",
            "num_eval_episodes=5",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("states seen"));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 1 + 4, "evaluations at 0, 1000, 2000, 3000");
    let out = bin().args(["--config", "tabular", "alpha=0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

// Potential-based shaping (Ng et al. 1999): F = γΦ(s′) − Φ(s), Φ(terminal) = 0,
// so over an episode that terminates at step T, Σ_t γ^t F_t = −Φ(s₀); over one
// truncated at T it is γ^T Φ(s_T) − Φ(s₀).

fn apple_world(shaping: AppleShaping, max_steps: usize, mode: RewardMode, gamma: f64) -> GridEnv {
    let cfg = GridEnvConfig::GridworldApple(AppleConfig { size: 6, max_steps, view: View::Absolute, shaping });
    let mut env = GridEnv::new(&cfg, mode, gamma, 4);
    env.reset();
    let GridEnv::Apple(w) = &mut env else { unreachable!() };
    (w.apple, w.plate) = ((2, 1), (4, 3));
    env
}

/// Discounted return and the steps taken, stopping at the episode's end.
fn discounted(env: &mut GridEnv, path: &[usize], gamma: f64) -> (f64, usize, bool) {
    let (mut g, mut disc) = (0.0, 1.0);
    for (t, &a) in path.iter().enumerate() {
        let s = env.step(a).unwrap();
        g += disc * s.reward;
        disc *= gamma;
        if s.terminated || s.truncated {
            return (g, t + 1, s.terminated);
        }
    }
    (g, path.len(), false)
}

const L: usize = 0;
const R: usize = 1;
const D: usize = 2;
const U: usize = 3;
const USE: usize = 4;

/// Φ of scenario A by its documented formula (6×6: 2N = 12).
fn apple_phi(s: &AppleShaping, stages_done: f64, agent: (usize, usize), target: (usize, usize)) -> f64 {
    let d = agent.0.abs_diff(target.0) + agent.1.abs_diff(target.1);
    s.subtask * stages_done - s.distance * d as f64 / 12.0
}

#[test]
fn apple_shaping_telescopes_to_minus_phi0_with_gamma_below_one() {
    let gamma = 0.9;
    let shaping = AppleShaping { subtask: 0.3, distance: 0.5, step_penalty: 0.01 };
    // Φ(s₀): nothing done, 3 cells from the apple at (2, 1).
    let phi0 = apple_phi(&shaping, 0.0, (0, 0), (2, 1));
    let direct = vec![R, R, U, USE, USE, R, R, U, U, USE];
    let detour = vec![U, USE, R, R, D, U, USE, L, R, USE, R, USE, U, R, U, D, U, USE];
    for path in [direct, detour] {
        let (sparse, n0, done0) =
            discounted(&mut apple_world(shaping.clone(), 100, RewardMode::Sparse, gamma), &path, gamma);
        let (shaped, n, done) =
            discounted(&mut apple_world(shaping.clone(), 100, RewardMode::Shaped, gamma), &path, gamma);
        assert!(done && done0 && n == path.len() && n0 == n, "{path:?} places the slices at its last step");
        assert!((sparse - gamma.powi(n as i32 - 1)).abs() < 1e-12, "{path:?}: the sparse 1 at the end, {sparse}");
        let penalties: f64 = (0..n).map(|t| shaping.step_penalty * gamma.powi(t as i32)).sum();
        let want = sparse - phi0 - penalties;
        assert!((shaped - want).abs() < 1e-12, "{path:?}: shaped {shaped} vs sparse − Φ(s₀) − penalties {want}");
    }
}

#[test]
fn a_truncated_apple_episode_keeps_the_potential_of_its_last_state() {
    let gamma = 0.9;
    let shaping = AppleShaping { subtask: 0.3, distance: 0.5, step_penalty: 0.0 };
    // Cut, carried, then the time limit one cell from the plate at (4, 3).
    let path = [R, R, U, USE, USE, R, R, U];
    let mut env = apple_world(shaping.clone(), path.len(), RewardMode::Shaped, gamma);
    let (g, n, done) = discounted(&mut env, &path, gamma);
    assert!(!done && n == path.len());
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert_eq!((w.stage, w.agent), (Stage::Carried, (4, 2)));
    let phi_t = apple_phi(&shaping, 2.0, (4, 2), (4, 3));
    let phi0 = apple_phi(&shaping, 0.0, (0, 0), (2, 1));
    let want = gamma.powi(n as i32) * phi_t - phi0;
    assert!((g - want).abs() < 1e-12, "truncated: {g} vs γ^T Φ(s_T) − Φ(s₀) = {want}");
}

#[test]
fn each_apple_step_pays_gamma_phi_next_minus_phi_and_the_stages_advance() {
    let gamma = 0.9;
    let sh = AppleShaping { subtask: 0.3, distance: 0.5, step_penalty: 0.0 };
    let (apple, plate) = ((2, 1), (4, 3));
    let mut env = apple_world(sh.clone(), 100, RewardMode::Shaped, gamma);
    // (action, agent after, stage after, stages done before → after, target before → after)
    let whole = (0.0, apple);
    let cut = (1.0, apple);
    let carried = (2.0, plate);
    let steps = [
        (R, (1, 0), Stage::Whole, whole, whole),
        (USE, (1, 0), Stage::Whole, whole, whole), // `use` off the apple: nothing
        (R, (2, 0), Stage::Whole, whole, whole),
        (U, (2, 1), Stage::Whole, whole, whole),
        (USE, (2, 1), Stage::Cut, whole, cut), // the cut: +γ·subtask on the apple's cell
        (L, (1, 1), Stage::Cut, cut, cut),
        (USE, (1, 1), Stage::Cut, cut, cut), // off the slices: no pick-up
        (R, (2, 1), Stage::Cut, cut, cut),
        (USE, (2, 1), Stage::Carried, cut, carried), // picked up: the target becomes the plate
        (R, (3, 1), Stage::Carried, carried, carried),
        (USE, (3, 1), Stage::Carried, carried, carried), // off the plate: nothing
        (R, (4, 1), Stage::Carried, carried, carried),
        (U, (4, 2), Stage::Carried, carried, carried),
        (U, (4, 3), Stage::Carried, carried, carried),
    ];
    let (mut agent, mut rewards) = ((0, 0), Vec::new());
    for (k, &(a, to, stage, (done0, target0), (done1, target1))) in steps.iter().enumerate() {
        let s = env.step(a).unwrap();
        rewards.push(s.reward);
        let GridEnv::Apple(w) = &env else { unreachable!() };
        assert_eq!((w.agent, w.stage), (to, stage), "step {k}");
        assert!(!s.terminated && !s.truncated, "step {k}");
        let want = gamma * apple_phi(&sh, done1, to, target1) - apple_phi(&sh, done0, agent, target0);
        assert!((s.reward - want).abs() < 1e-12, "step {k}: reward {} vs γΦ(s′) − Φ(s) = {want}", s.reward);
        agent = to;
    }
    // Placing ends the episode: 1 + γ·Φ(terminal) − Φ(s), Φ(terminal) = 0.
    let s = env.step(USE).unwrap();
    let GridEnv::Apple(w) = &env else { unreachable!() };
    assert!(s.terminated && w.stage == Stage::Placed);
    let want = 1.0 - apple_phi(&sh, 2.0, plate, plate);
    assert!((s.reward - want).abs() < 1e-12, "placing: {} vs 1 − 2·subtask = {want}", s.reward);
    // The same in numbers: the cut pays γ·0.3; the pick-up γ·(0.6 − 0.5·4/12) − 0.3, the plate 4 cells off.
    assert!((rewards[4] - 0.27).abs() < 1e-12, "cut: {}", rewards[4]);
    assert!((rewards[8] - (0.9 * (0.6 - 0.5 * 4.0 / 12.0) - 0.3)).abs() < 1e-12, "pick-up: {}", rewards[8]);
}

#[test]
fn mines_shaping_telescopes_with_gamma_below_one_and_its_penalties() {
    let gamma = 0.9;
    let shaping = MinesShaping { distance: 0.5, step_penalty: 0.01, mine_penalty: 0.2 };
    let path = [1, 3, 1, 2, 3, 1, 3, 1]; // (0,0) → (4, 2) through the mine at (1, 1)
    let mut env = GridEnv::new(&mines(8, shaping.clone()), RewardMode::Shaped, gamma, 1);
    env.reset();
    let GridEnv::Mines(w) = &mut env else { unreachable!() };
    (w.goal, w.mines) = ((4, 2), vec![(1, 1), (7, 7)]);
    let (mut g, mut disc, mut penalties) = (0.0, 1.0, 0.0);
    for (t, &a) in path.iter().enumerate() {
        let s = env.step(a).unwrap();
        assert_eq!(s.terminated, t + 1 == path.len(), "step {t}");
        g += disc * s.reward;
        penalties += disc * (shaping.step_penalty + shaping.mine_penalty * f64::from(u8::from(s.mine)));
        disc *= gamma;
    }
    let phi0 = -0.5 * 6.0 / 16.0;
    let want = gamma.powi(path.len() as i32 - 1) - phi0 - penalties;
    assert!(penalties > 0.2, "the mine at (1, 1) is visited");
    assert!((g - want).abs() < 1e-12, "{g} vs sparse − Φ(s₀) − penalties = {want}");
}

/// The tabular job saves its table at each evaluation; `hammerlab eval`
/// repeats the final evaluation from it (same layouts, same tie stream).
#[test]
fn the_tabular_table_reevaluates_to_the_final_evaluation() {
    let dir = tmp("tabular-ckpt");
    let out = bin()
        .args([
            "--config",
            "tabular",
            "reward=shaped",
            "num_train_steps=30000",
            "eval_every=10000",
            "num_eval_episodes=10",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again = bin().arg("eval").arg(&dir).output().unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let header: Vec<&str> = eval.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = eval.lines().last().unwrap().split(',').collect();
    let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()].parse::<f64>().unwrap();
    // The table has learned something (a random policy scores 0 here), so replaying it means something.
    assert!(col("episode_success") > 0.0, "{eval}");
    let re = std::fs::read_to_string(dir.join("reeval_1.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        re.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 10);
    let mean = |i: usize| rows.iter().map(|r| r[i]).sum::<f64>() / rows.len() as f64;
    assert!((mean(1) - col("episode_reward")).abs() < 1e-9, "return {} vs {}", mean(1), col("episode_reward"));
    assert!((mean(3) - col("episode_length")).abs() < 1e-9, "length {} vs {}", mean(3), col("episode_length"));
    let _ = std::fs::remove_dir_all(&dir);
}
