//! Fetch reach and push on MuJoCo 2.2.2 (Gymnasium-Robotics 1.4.2's semantics): the setup's grip position,
//! goal and block placement, observation layout, the pure reward, a scripted
//! P-controller that solves reach, determinism, and `hammerlab trace` on it.

use crate::common::bin;
use hammerlab::envs::fetch::{
    compute_reward, goal_distance, mat2euler, reach_controller, FetchConfig, FetchEnv, FetchTask,
};
use std::io::Write;
use std::process::Stdio;

fn cfg(task: FetchTask) -> FetchConfig {
    FetchConfig { name: task, max_episode_steps: 50, distance_threshold: 0.05, target_range: 0.15, obj_range: 0.15 }
}

#[test]
fn setup_puts_the_grip_where_2_2_2_does() {
    let env = FetchEnv::new(&cfg(FetchTask::FetchReach), 0).unwrap();
    let g = env.initial_grip();
    let want = [1.34185502, 0.74910051, 0.53470695];
    for i in 0..3 {
        assert!((g[i] - want[i]).abs() < 1e-6, "initial grip {g:?}, MuJoCo 2.2.2 gives {want:?}");
    }
    assert!(env.data().warnings().is_empty());
}

#[test]
fn goals_and_blocks_are_drawn_in_their_boxes() {
    for task in [FetchTask::FetchReach, FetchTask::FetchPush] {
        let mut env = FetchEnv::new(&cfg(task), 3).unwrap();
        let g0 = env.initial_grip();
        let mut spread = [0.0f64; 3];
        for _ in 0..200 {
            let obs = env.reset().unwrap();
            assert_eq!(obs.observation.len(), task.obs_dim());
            let goal = env.goal();
            for i in 0..2 {
                assert!((goal[i] - g0[i]).abs() <= 0.15 + 1e-12, "{task:?} goal {goal:?}");
                spread[i] = spread[i].max((goal[i] - g0[i]).abs());
            }
            match task {
                FetchTask::FetchReach => {
                    assert!((goal[2] - g0[2]).abs() <= 0.15 + 1e-12);
                    spread[2] = spread[2].max((goal[2] - g0[2]).abs());
                    assert_eq!(obs.achieved_goal, [obs.observation[0], obs.observation[1], obs.observation[2]]);
                }
                FetchTask::FetchPush => {
                    let obj = env.object_pos().unwrap();
                    let d = ((obj[0] - g0[0]).powi(2) + (obj[1] - g0[1]).powi(2)).sqrt();
                    assert!(
                        d >= 0.1 && (obj[0] - g0[0]).abs() <= 0.15 && (obj[1] - g0[1]).abs() <= 0.15,
                        "block {obj:?}"
                    );
                    // On the table: the goal at the block's resting height, the block there too.
                    assert!((goal[2] - obj[2]).abs() < 1e-3, "push goal z {} vs block z {}", goal[2], obj[2]);
                    assert!((obj[2] - 0.425).abs() < 0.01, "block z {}", obj[2]);
                    let ag = obs.achieved_goal;
                    assert_eq!(ag, [obs.observation[3], obs.observation[4], obs.observation[5]]);
                    for i in 0..3 {
                        assert!((obs.observation[6 + i] - (obs.observation[3 + i] - obs.observation[i])).abs() < 1e-6);
                    }
                }
            }
            assert_eq!(obs.desired_goal, goal.map(|v| v as f32));
        }
        // The draws cover the box, not a corner of it.
        let dims = if task == FetchTask::FetchReach { 3 } else { 2 };
        for s in &spread[..dims] {
            assert!(*s > 0.13, "{task:?}: goals reach only {spread:?} from the centre");
        }
    }
}

#[test]
fn reward_is_a_pure_function_of_the_goals() {
    assert_eq!(compute_reward(&[0.0, 0.0, 0.0], &[0.049, 0.0, 0.0], 0.05), 0.0);
    assert_eq!(compute_reward(&[0.0, 0.0, 0.0], &[0.03, 0.03, 0.03], 0.05), -1.0); // 0.052
    assert_eq!(compute_reward(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 0.05), 0.0);
    assert!((goal_distance(&[1.0, 2.0, 2.0], &[0.0, 0.0, 0.0]) - 3.0).abs() < 1e-6);
}

#[test]
fn mat2euler_inverts_known_rotations() {
    assert_eq!(mat2euler(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]), [0.0, 0.0, 0.0]);
    // A rotation of 0.3 rad about z: Gymnasium's convention gives euler z = 0.3.
    let (c, s) = (0.3f64.cos(), 0.3f64.sin());
    let e = mat2euler(&[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
    assert!((e[2] - 0.3).abs() < 1e-12 && e[0].abs() < 1e-12 && e[1].abs() < 1e-12, "{e:?}");
}

#[test]
fn a_p_controller_solves_reach_on_100_seeded_goals() {
    let mut env = FetchEnv::new(&cfg(FetchTask::FetchReach), 11).unwrap();
    let mut worst = 0;
    for k in 0..100 {
        let mut obs = env.reset().unwrap();
        let mut reached = None;
        for t in 1..=50 {
            let s = env.step(&reach_controller(&obs, 1.0)).unwrap();
            obs = s.obs;
            if s.success {
                reached = Some(t);
                assert_eq!(s.reward, 0.0);
                break;
            }
            assert_eq!(s.reward, -1.0);
        }
        let t = reached.unwrap_or_else(|| panic!("goal {k} {:?} not reached in 50 steps", env.goal()));
        assert!(t < 50, "goal {k} reached only at step {t}");
        worst = worst.max(t);
    }
    // A real controller, not luck: goals up to 0.26 m away take several steps.
    assert!(worst >= 3, "every goal reached within {worst} steps");
}

#[test]
fn doing_nothing_does_not_reach_and_episodes_truncate_at_50() {
    let mut env = FetchEnv::new(&cfg(FetchTask::FetchReach), 5).unwrap();
    env.reset().unwrap();
    let g = env.set_goal([1.34185502 + 0.1, 0.74910051, 0.53470695]);
    assert!(goal_distance(&g.achieved_goal, &g.desired_goal) > 0.09);
    for t in 1..=50 {
        let s = env.step(&[0.0; 4]).unwrap();
        assert!(!s.success);
        assert_eq!(s.truncated, t == 50);
    }
    // The gripper stays put without commands (it sags ~9 mm in z over 50 steps on 2.2.2).
    let p = env.grip_pos();
    assert!((p[0] - 1.34185502).abs() < 5e-3 && (p[2] - 0.53470695).abs() < 1.5e-2, "{p:?}");
}

#[test]
fn pushing_into_the_block_moves_it_and_seeds_repeat() {
    let run = |seed: u64| {
        let mut env = FetchEnv::new(&cfg(FetchTask::FetchPush), seed).unwrap();
        let obs = env.reset().unwrap();
        let start = env.object_pos().unwrap();
        let mut trail = vec![];
        // Go behind the block (away from the initial grip), down to its height, then push through it.
        let g0 = env.initial_grip();
        let dir = [start[0] - g0[0], start[1] - g0[1]];
        let n = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt();
        let dir = [dir[0] / n, dir[1] / n];
        let mut o = obs;
        assert_eq!(o.observation.len(), 25);
        for t in 0..50 {
            let grip = env.grip_pos();
            let target = if t < 15 {
                [start[0] - 0.08 * dir[0], start[1] - 0.08 * dir[1], start[2] + 0.1]
            } else if t < 25 {
                [start[0] - 0.08 * dir[0], start[1] - 0.08 * dir[1], start[2]]
            } else {
                [start[0] + 0.1 * dir[0], start[1] + 0.1 * dir[1], start[2]]
            };
            let a: Vec<f32> =
                (0..3).map(|i| ((target[i] - grip[i]) / 0.05).clamp(-1.0, 1.0) as f32).chain([0.0]).collect();
            o = env.step(&a).unwrap().obs;
            trail.push(o.observation.clone());
        }
        let end = env.object_pos().unwrap();
        (start, end, trail)
    };
    let (start, end, trail) = run(2);
    let moved = ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2)).sqrt();
    assert!(moved > 0.05, "block moved {moved} m: {start:?} → {end:?}");
    let (_, _, again) = run(2);
    assert_eq!(trail, again, "same seed, same trajectory");
    let (other, _, _) = run(3);
    assert_ne!(other, start, "another seed, another block position");
}

#[test]
fn trace_prints_grip_and_goal_per_step() {
    let mut child = bin()
        .args(["trace", "--config", "her", "env=fetch_reach", "--actions", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"1 0 0\n1 0 0 0\n0 0 1\n").unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "step,grip_x,grip_y,grip_z,goal_x,goal_y,goal_z,distance,reward,success,truncated");
    assert_eq!(lines.len(), 5, "{text}");
    let x = |l: &str| l.split(',').nth(1).unwrap().parse::<f64>().unwrap();
    assert!((x(lines[1]) - 1.34185502).abs() < 1e-6);
    assert!(x(lines[3]) - x(lines[1]) > 0.05, "two steps of +x moved the grip {} m", x(lines[3]) - x(lines[1]));
    let bad =
        bin().args(["trace", "--config", "her", "env=fetch_reach", "--actions", "-"]).stdin(Stdio::piped()).spawn();
    let mut bad = bad.unwrap();
    bad.stdin.take().unwrap().write_all(b"1 0\n").unwrap();
    assert!(!bad.wait().unwrap().success());
}

/// Centroid (x, y) of the strongly red pixels of a frame, and their count.
fn red_centroid(rgb: &[u8], width: usize) -> (f64, f64, usize) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        if p[0] > 150 && p[1] < 60 && p[2] < 60 {
            sx += (i % width) as f64;
            sy += (i / width) as f64;
            n += 1;
        }
    }
    (sx / n.max(1) as f64, sy / n.max(1) as f64, n)
}

#[test]
fn frames_draw_the_goal_where_it_is() {
    use hammerlab::sim::render::{RenderConfig, Renderer};
    let mut env = FetchEnv::new(&cfg(FetchTask::FetchReach), 1).unwrap();
    env.reset().unwrap();
    let rc = RenderConfig {
        width: 160,
        height: 160,
        azimuth: 180.0,
        elevation: -10.0,
        distance: 1.6,
        lookat: [1.3, 0.75, 0.55],
        ..Default::default()
    };
    let mut r = Renderer::new(env.model(), &rc).unwrap();
    let g0 = env.initial_grip();
    let mut centroid = |env: &mut FetchEnv, dy: f64| {
        env.set_goal([g0[0], g0[1] + dy, g0[2]]);
        env.show_goal();
        let f = r.render(env.data_mut()).unwrap();
        red_centroid(&f.rgb, f.width)
    };
    let (xa, _, na) = centroid(&mut env, -0.15);
    let (xb, _, nb) = centroid(&mut env, 0.15);
    assert!(na > 5 && nb > 5, "the goal sphere is not in the frame ({na}, {nb} red pixels)");
    // The camera looks along the x axis: y in the world is x in the image.
    assert!((xa - xb).abs() > 20.0, "moving the goal 0.3 m in y moved its image from x {xa:.1} to {xb:.1}");
}
