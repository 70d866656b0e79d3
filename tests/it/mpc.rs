//! The predictive-sampling planner (`hammerlab::mpc`): bit-identical knots
//! and states for 1, 2 and 3 threads, the seed's effect, short runs of both
//! tasks writing their CSVs, the quadruped's goal circle (clockwise for a
//! negative turn rate), the hand's drop rule ending a run, and config errors
//! (exit 2, one line naming the key, no run directory). The planner's own
//! properties: candidate 0 is the un-noised nominal, the noisy knots lie in
//! ctrlrange, the cheapest candidate wins (the lowest index among equals), and
//! a rollout's cost window is MJPC's (T = horizon / timestep + 1 states, the
//! start state with its control, the last with the control before it).
//! Norms and splines are tested against hand-computed values in
//! `src/mpc/norm.rs` and `src/mpc/spline.rs`.

use crate::common::{bin, root, tmp};
use hammerlab::config::compose;
use hammerlab::mpc::planner::{rollout, rollout_each, Planner};
use hammerlab::mpc::spline::{Interpolation, Spline};
use hammerlab::mpc::task::Task;
use hammerlab::mpc::MpcConfig;
use hammerlab::sim::Data;

fn config(overrides: &[&str]) -> MpcConfig {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&root().join("cfgs"), "mpc", &o).unwrap().typed().unwrap()
}

/// The nominal knots after `plans` planning steps (the system stepped in
/// between, as the job does), as bits, and how often a noisy candidate won.
fn knots_after(cfg: &MpcConfig, plans: usize) -> (Vec<u64>, usize) {
    let r = cfg.resolved();
    let (task, mut data) = cfg.start().unwrap();
    let model = task.model().clone();
    let task = &*task;
    let mut planner = Planner::new(&r.planner, task, data.time(), cfg.planner_rng()).unwrap();
    let substeps = (r.planner.agent_dt / model.timestep()).round() as usize;
    let (mut u, mut moved) = (vec![0.0; model.nu()], 0);
    for _ in 0..plans {
        task.prepare(&mut data);
        let stats = planner.plan(&data, task).unwrap();
        moved += usize::from(stats.best != 0);
        for _ in 0..substeps {
            planner.action(data.time(), &mut u);
            data.ctrl_mut().copy_from_slice(&u);
            data.step().unwrap();
        }
    }
    let mut bits: Vec<u64> = planner.nominal.values.iter().map(|v| v.to_bits()).collect();
    bits.extend(data.qpos().iter().map(|v| v.to_bits()));
    (bits, moved)
}

#[test]
fn a_fixed_seed_gives_the_same_knots_bit_for_bit_with_1_and_2_threads() {
    for task in ["hand", "quadruped"] {
        let base = [format!("task={task}"), "planner.horizon=0.1".into(), "planner.samples=7".into()];
        let with = |extra: &[&str]| {
            let mut o: Vec<&str> = base.iter().map(String::as_str).collect();
            o.extend(extra);
            config(&o)
        };
        let (one, moved) = knots_after(&with(&["planner.threads=1"]), 6);
        let (two, _) = knots_after(&with(&["planner.threads=2"]), 6);
        let (three, _) = knots_after(&with(&["planner.threads=3"]), 6);
        assert!(moved > 0, "{task}: a noisy candidate should win at least once in 6 steps");
        assert!(one == two && one == three, "{task}: knots and state differ between thread counts");
        let (other_seed, _) = knots_after(&with(&["planner.threads=2", "seed=2"]), 6);
        assert_ne!(one, other_seed, "{task}: the seed must change the planner's draws");
    }
}

#[test]
fn short_runs_write_their_csvs() {
    for (task, extra, metric) in
        [("hand", "duration=0.05", "orientation_error_deg"), ("quadruped", "duration=0.1", "tracking_error")]
    {
        let dir = tmp(task);
        let out = bin()
            .args(["--config", "mpc", &format!("task={task}"), extra, "planner.horizon=0.04"])
            .arg(format!("run_dir={}", dir.display()))
            .output()
            .unwrap();
        assert!(out.status.success(), "{task}: {}", String::from_utf8_lossy(&out.stderr));
        let rows = std::fs::read_to_string(dir.join("mpc.csv")).unwrap();
        let header = rows.lines().next().unwrap();
        for col in ["frame", "step", "time", "total", metric, "planner_ms", "real_time_factor"] {
            assert!(header.split(',').any(|c| c == col), "{task}: no column {col} in {header}");
        }
        assert_eq!(rows.lines().count(), 1 + 5, "{task}: header + 5 planning steps");
        let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        assert!(eval.starts_with("frame,step,episode_success,"), "{eval}");
        assert_eq!(eval.lines().count(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn bad_keys_and_values_exit_2_with_one_line_naming_the_key() {
    let dir = tmp("bad");
    let run_dir = format!("run_dir={}", dir.display());
    for (args, key) in [
        (vec!["planner.sigmaa=0.1"], "planner.sigmaa"),
        (vec!["planner.horizon=-1"], "planner.horizon"),
        (vec!["planner.interpolation=quintic"], "planner.interpolation"),
        (vec!["cost.w=[20,3,10]"], "cost.w"),
        (vec!["task=quadruped", "cost.w=[-1,5,0.25,-0.25]"], "cost.w"),
        (vec!["cost.norm=[l22,quadratic,quadratic,cubic]"], "cost.norm"),
        (vec!["task.hand.drop_below=0"], "task.hand.drop_below"),
        (vec!["duration=0"], "duration"),
    ] {
        let out = bin().args(["--config", "mpc"]).args(&args).arg(&run_dir).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(key), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!dir.exists(), "{args:?}: a run directory was created");
    }
}

#[test]
fn the_quadruped_goal_walks_a_circle_clockwise_for_a_negative_turn_rate() {
    use hammerlab::mpc::quadruped::Quadruped;
    let cfg = config(&["task=quadruped", "cost.w=[1,5,0.25,-0.25]"]);
    let t = &cfg.task;
    let q = Quadruped::new(&t.model, t.quadruped.as_ref().unwrap(), &cfg.resolved().cost).unwrap();
    // Before a reset the goal starts at the origin heading +x; radius 0.25/0.25 = 1 m.
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
    let quarter = std::f64::consts::PI / 2.0 / 0.25;
    assert!(close(q.goal(0.0), [0.0, 0.0, 0.0]));
    // A quarter turn later it is 1 m ahead and 1 m to the right (−y), heading −y.
    assert!(close(q.goal(quarter), [1.0, -1.0, -std::f64::consts::FRAC_PI_2]), "{:?}", q.goal(quarter));
    // Half a turn: 2 m to the right, heading back (−x).
    let half = q.goal(2.0 * quarter);
    assert!(half[0].abs() < 1e-12 && (half[1] + 2.0).abs() < 1e-12);
    // It moves at w2 = 0.25 m/s.
    let (a, b) = (q.goal(1.0), q.goal(1.0 + 1e-6));
    assert!((((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() / 1e-6 - 0.25).abs() < 1e-6);
}

#[test]
fn a_dropped_cube_ends_the_episode_and_is_logged() {
    // A palm point 17 cm above the palm: the resting cube is "below the palm" at once.
    let dir = tmp("drop");
    let out = bin()
        .args(["--config", "mpc", "task.hand.palm_offset=[0,-0.2,0.08]", "duration=0.5", "planner.horizon=0.02"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = std::fs::read_to_string(dir.join("mpc.csv")).unwrap();
    assert_eq!(rows.lines().count(), 2, "the run stops after its first planning step");
    let eval: Vec<String> = std::fs::read_to_string(dir.join("eval.csv")).unwrap().lines().map(String::from).collect();
    let col = |name: &str| eval[0].split(',').position(|c| c == name).unwrap();
    let values: Vec<&str> = eval[1].split(',').collect();
    assert_eq!((values[col("dropped")], values[col("episode_success")]), ("1", "0"));
    let log = std::fs::read_to_string(dir.join("log.txt")).unwrap();
    assert!(log.contains("the cube fell out of the hand at t = 0.01 s"), "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A task at its start state and a planner for it; the system is stepped
/// between planning steps as the job does (`advance`).
struct Bench {
    task: Box<dyn Task>,
    data: Data,
    planner: Planner,
    substeps: usize,
}

impl Bench {
    fn new(overrides: &[&str]) -> Bench {
        let cfg = config(overrides);
        let r = cfg.resolved();
        let (task, data) = cfg.start().unwrap();
        let planner = Planner::new(&r.planner, &*task, data.time(), cfg.planner_rng()).unwrap();
        let substeps = (r.planner.agent_dt / task.model().timestep()).round() as usize;
        Bench { task, data, planner, substeps }
    }

    fn plan(&mut self) -> hammerlab::mpc::planner::PlanStats {
        self.task.prepare(&mut self.data);
        self.planner.plan(&self.data, &*self.task).unwrap()
    }

    fn advance(&mut self) {
        let mut u = vec![0.0; self.task.model().nu()];
        for _ in 0..self.substeps {
            self.planner.action(self.data.time(), &mut u);
            self.data.ctrl_mut().copy_from_slice(&u);
            self.data.step().unwrap();
        }
    }
}

#[test]
fn candidate_0_is_the_un_noised_nominal_and_the_noisy_knots_lie_in_ctrlrange() {
    // σ = 2 rad against the hand's ranges of a few tenths to 2 rad: most draws leave the range.
    let mut b = Bench::new(&["planner.horizon=0.02", "planner.samples=8", "planner.sigma=2"]);
    let (lo, hi) = (b.planner.bounds().0.to_vec(), b.planner.bounds().1.to_vec());
    assert!(lo.iter().chain(&hi).all(|v| v.is_finite()), "every hand actuator has a ctrlrange");
    let (mut at_bound, mut values) = (0, 0);
    for step in 0..4 {
        let before = b.planner.nominal.clone();
        let t = b.data.time();
        b.plan();
        let cands = &b.planner.last_candidates;
        assert_eq!(cands.len(), 8);
        let (p, dim) = (cands[0].knots(), cands[0].dim);
        let times: Vec<f64> = (0..p).map(|j| t + j as f64 * 0.02 / (p - 1) as f64).collect();
        assert_eq!(cands[0], before.resampled(times.clone()), "step {step}: candidate 0 is not the resampled nominal");
        for (i, c) in cands.iter().enumerate().skip(1) {
            assert_eq!(c.times, times, "step {step}: candidate {i}'s knot times");
            assert!(c.values.iter().zip(&cands[0].values).any(|(a, b)| a != b), "step {step}: candidate {i} is not noisy");
            for (k, &v) in c.values.iter().enumerate() {
                let (a, z) = (lo[k % dim], hi[k % dim]);
                assert!(a <= v && v <= z, "step {step}: candidate {i} knot value {k} = {v} outside [{a}, {z}]");
                at_bound += usize::from(v == a || v == z);
                values += 1;
            }
        }
        b.advance();
    }
    assert!(at_bound * 3 > values, "σ = 2 should push most values onto a bound ({at_bound} of {values})");
}

#[test]
fn the_cheapest_candidate_wins_and_never_costs_more_than_the_nominal() {
    let mut b = Bench::new(&["task=quadruped", "planner.horizon=0.1", "planner.samples=12"]);
    let mut moved = 0;
    for step in 0..8 {
        let stats = b.plan();
        let costs = &b.planner.last_costs;
        let min = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let first = costs.iter().position(|&c| c == min).unwrap();
        assert!(costs.iter().any(|&c| c > min), "step {step}: the candidates' costs should differ: {costs:?}");
        assert_eq!((stats.best, stats.best_cost, stats.nominal_cost), (first, min, costs[0]), "step {step}: {costs:?}");
        assert!(stats.best_cost <= stats.nominal_cost);
        assert_eq!(b.planner.nominal, b.planner.last_candidates[first], "step {step}: the winner is the new nominal");
        moved += usize::from(first != 0);
        b.advance();
    }
    assert!(moved > 0, "a noisy candidate should win at least once in 8 steps");
}

#[test]
fn among_equal_costs_the_lowest_index_wins() {
    let mut b = Bench::new(&["planner.horizon=0.02", "planner.samples=6"]);
    b.task.prepare(&mut b.data);
    let cands = b.planner.candidates(b.data.time());
    b.planner.choose(&b.data, &*b.task, cands.clone()).unwrap();
    let costs = b.planner.last_costs.clone();
    let min = costs.iter().copied().fold(f64::INFINITY, f64::min);
    let best = costs.iter().position(|&c| c == min).unwrap();
    let worse = costs.iter().position(|&c| c.is_finite() && c > min).expect("a dearer candidate");
    // The same knots cost the same, bit for bit: [worse, best, best, best] picks index 1, [best, best] index 0.
    for (list, want) in [(vec![worse, best, best, best], 1), (vec![best, best], 0), (vec![worse, best, worse, best], 1)] {
        let picked: Vec<Spline> = list.iter().map(|&i| cands[i].clone()).collect();
        let stats = b.planner.choose(&b.data, &*b.task, picked).unwrap();
        assert_eq!((stats.best, stats.best_cost), (want, min), "{list:?}: {:?}", b.planner.last_costs);
    }
}

/// A quadruped whose only cost is the effort term (the controls, quadratic).
fn effort_only() -> Bench {
    Bench::new(&["task=quadruped", "cost.w=[0,0,0,0]", "cost.c=[0,0,0,1,0]"])
}

#[test]
fn a_rollout_averages_over_t_states_the_start_with_its_control_the_last_with_the_one_before() {
    let b = effort_only();
    let (task, planner) = (&*b.task, &b.planner);
    // quadruped: horizon 0.35 s, timestep 0.005 s: T = 0.35 / 0.005 + 1 = 71 states, 70 mj_steps.
    assert_eq!((planner.rollout_states(), planner.rollout_steps()), (71, 70));
    let hand = Bench::new(&[]);
    assert_eq!((hand.planner.rollout_states(), hand.planner.rollout_steps()), (126, 125));
    let (lo, hi) = planner.bounds();
    let nu = lo.len();
    assert!(lo.iter().chain(hi).all(|v| v.is_finite()), "every quadruped actuator has a ctrlrange");
    let mix = |f: f64| -> Vec<f64> { (0..nu).map(|i| lo[i] + f * (hi[i] - lo[i])).collect() };
    // Zero-order hold: u₀ = a at the start state's time, b from half a timestep on.
    let (a, u) = (mix(0.9), mix(0.4));
    let t0 = b.data.time();
    let dt = task.model().timestep();
    let c = Spline { times: vec![t0, t0 + 0.5 * dt], values: [a.clone(), u.clone()].concat(), dim: nu, interpolation: Interpolation::Zero };
    let effort = |v: &[f64]| {
        let mut r = vec![0.0; task.costs().dim()];
        let at = task.costs().dim() - 3 - nu;
        r[at..at + nu].copy_from_slice(v);
        task.costs().total(&r)
    };
    let (qa, qb) = (effort(&a), effort(&u));
    assert!(qa > 2.0 * qb && qb > 0.0, "{qa} {qb}");
    let t = planner.rollout_states();
    let mut d = Data::new(task.model()).unwrap();
    let mut each = Vec::new();
    assert!(rollout_each(&mut d, &b.data, &c, t, task, lo, hi, |v| each.push(v)));
    let mut want = vec![qb; t];
    want[0] = qa;
    assert_eq!(each, want, "per-state costs: the start state's control a, then b, b repeated at the last state");
    let avg = rollout(&mut d, &b.data, &c, t, task, lo, hi);
    let expect = (qa + (t - 1) as f64 * qb) / t as f64;
    assert!((avg - expect).abs() <= 1e-12 * expect, "average {avg}, MJPC's window gives {expect}");
}

#[test]
fn each_rollout_state_is_costed_as_that_state_with_its_own_time_and_control() {
    // The default quadruped cost reads xpos, xmat, qpos, qvel, ctrl and the goal at the state's time.
    let mut b = Bench::new(&["task=quadruped", "planner.horizon=0.1"]);
    b.plan();
    b.advance();
    b.task.prepare(&mut b.data);
    let c = b.planner.candidates(b.data.time()).swap_remove(1);
    let (task, planner, start) = (&*b.task, &b.planner, &b.data);
    let (lo, hi) = planner.bounds();
    let t = planner.rollout_states();
    let mut d = Data::new(task.model()).unwrap();
    let mut each = Vec::new();
    assert!(rollout_each(&mut d, start, &c, t, task, lo, hi, |v| each.push(v)));
    assert_eq!(each.len(), t);
    // State k on its own: k mj_steps with u₀ … u_{k−1}, then uₖ applied (the last state: u_{T−2}) and mj_forward.
    let mut u = vec![0.0; lo.len()];
    let mut r = vec![0.0; task.costs().dim()];
    for k in [0, 1, t / 2, t - 1] {
        let mut e = Data::new(task.model()).unwrap();
        e.copy_from(start);
        for _ in 0..k.min(t - 1) {
            c.eval(e.time(), &mut u);
            u.iter_mut().zip(lo.iter().zip(hi)).for_each(|(v, (&a, &z))| *v = v.clamp(a, z));
            e.ctrl_mut().copy_from_slice(&u);
            e.step().unwrap();
        }
        if k < t - 1 {
            c.eval(e.time(), &mut u);
            u.iter_mut().zip(lo.iter().zip(hi)).for_each(|(v, (&a, &z))| *v = v.clamp(a, z));
            e.ctrl_mut().copy_from_slice(&u);
        }
        e.forward().unwrap();
        task.residual(&e, &mut r);
        let want = task.costs().total(&r);
        assert!((each[k] - want).abs() <= 1e-9 * want.abs().max(1e-6), "state {k}: rollout {} against {want}", each[k]);
    }
}

/// The noisy candidates are the nominal plus N(0, σ²) per knot: away from
/// the bounds, their deviations have mean ~0 and standard deviation ~σ.
#[test]
fn the_knot_noise_is_gaussian_with_sigma() {
    let sigma = 0.01;
    let mut b = Bench::new(&["planner.horizon=0.02", "planner.samples=64", &format!("planner.sigma={sigma}")]);
    let (lo, hi) = (b.planner.bounds().0.to_vec(), b.planner.bounds().1.to_vec());
    let cands = b.planner.candidates(b.data.time());
    let mut d = Vec::new();
    for c in &cands[1..] {
        for (k, (v, v0)) in c.values.iter().zip(&cands[0].values).enumerate() {
            let i = k % c.dim;
            // Away from the bounds (no clamping within 5σ).
            if *v0 > lo[i] + 5.0 * sigma && *v0 < hi[i] - 5.0 * sigma {
                d.push(v - v0);
            }
        }
    }
    assert!(d.len() > 1000, "{} deviations", d.len());
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(mean.abs() < 0.1 * sigma, "mean {mean}");
    assert!((sd / sigma - 1.0).abs() < 0.1, "sd {sd} against σ {sigma}");
}

/// The control applied is the nominal's value at t, clamped to ctrlrange.
#[test]
fn the_action_is_the_nominal_at_t_clamped_to_ctrlrange() {
    let mut b = Bench::new(&["planner.horizon=0.02", "planner.samples=4"]);
    b.plan();
    let (lo, hi) = (b.planner.bounds().0.to_vec(), b.planner.bounds().1.to_vec());
    let t = b.data.time() + 0.005;
    let dim = lo.len();
    let (mut want, mut got) = (vec![0.0; dim], vec![f64::NAN; dim]);
    // Inside the range: the nominal itself.
    for (k, v) in b.planner.nominal.values.iter_mut().enumerate() {
        let i = k % dim;
        *v = lo[i] + 0.3 * (hi[i] - lo[i]);
    }
    b.planner.nominal.eval(t, &mut want);
    b.planner.action(t, &mut got);
    assert_eq!(got, want);
    // Beyond it: the bounds.
    for (k, v) in b.planner.nominal.values.iter_mut().enumerate() {
        let i = k % dim;
        *v = if k % 2 == 0 { hi[i] + 1.0 } else { lo[i] - 1.0 };
    }
    b.planner.action(t, &mut got);
    for i in 0..dim {
        assert!(got[i] >= lo[i] && got[i] <= hi[i], "actuator {i}: {} outside [{}, {}]", got[i], lo[i], hi[i]);
    }
    assert!(got.iter().zip(&hi).any(|(g, h)| g == h) || got.iter().zip(&lo).any(|(g, l)| g == l), "{got:?}");
}
