//! The predictive-sampling planner (`hammerlab::mpc`): bit-identical knots
//! and states for 1, 2 and 3 threads, the seed's effect, short runs of both
//! tasks writing their CSVs, the quadruped's goal circle (clockwise for a
//! negative turn rate), the hand's drop rule ending a run, and config errors
//! (exit 2, one line naming the key, no run directory). Norms and splines are
//! tested against hand-computed values in `src/mpc/norm.rs` and `src/mpc/spline.rs`.

use crate::common::{bin, root, tmp};
use hammerlab::config::compose;
use hammerlab::mpc::planner::Planner;
use hammerlab::mpc::MpcConfig;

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
