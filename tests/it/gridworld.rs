//! CS224R HW2 Problem 1 with the handout's defaults.

use hammerlab::algos::q_learning::{train_scenario, QLearningConfig};
use hammerlab::config::compose;
use hammerlab::envs::gridworld::Outcome;
use std::path::Path;

fn cfg(overrides: &[&str]) -> QLearningConfig {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&dir, "gridworld", &o).unwrap().typed().unwrap()
}

fn solve(c: &QLearningConfig, name: &str) -> hammerlab::algos::q_learning::ScenarioResult {
    let mut episodes = 0;
    let r = train_scenario(c, name, c.scenarios[name], |_| {
        episodes += 1;
        Ok(())
    })
    .unwrap();
    assert_eq!(episodes, c.num_episodes);
    r
}

#[test]
fn scenario_1_reaches_goal_1_in_7_steps() {
    let c = cfg(&[]);
    let r = solve(&c, "1");
    assert_eq!(r.outcome, Outcome::Goal1);
    assert_eq!(r.actions.len(), 7);
    assert_eq!(r.total_reward, 3.0);
    assert_eq!(*r.trajectory.last().unwrap(), (4, 3));
}

#[test]
fn scenario_2_reaches_goal_2_in_4_steps() {
    let c = cfg(&[]);
    let r = solve(&c, "2");
    assert_eq!(r.outcome, Outcome::Goal2);
    assert_eq!(r.actions.len(), 4);
    assert_eq!(r.total_reward, -3.0);
}

#[test]
fn scenario_3_times_out_with_reward_20() {
    let c = cfg(&[]);
    let r = solve(&c, "3");
    assert_eq!(r.outcome, Outcome::Timeout);
    assert_eq!(r.actions.len(), 20);
    assert_eq!(r.total_reward, 20.0);
    // Living forever is worth ~1/(1-γ): every start action should be near 50.
    assert!(r.start_q.iter().all(|&q| q > 40.0), "{:?}", r.start_q);
}

#[test]
fn same_seed_same_table_other_seed_differs() {
    let a = solve(&cfg(&[]), "1");
    let b = solve(&cfg(&[]), "1");
    assert_eq!(a.q, b.q);
    let c = solve(&cfg(&["seed=5"]), "1");
    assert_ne!(a.q, c.q);
}

#[test]
fn no_learning_without_episodes_means_a_timeout() {
    let c = cfg(&["num_episodes=0"]);
    let r = solve(&c, "1");
    assert_eq!(r.outcome, Outcome::Timeout);
}

#[test]
fn the_policy_grid_says_what_its_marks_mean() {
    let c = cfg(&[]);
    let r = solve(&c, "1");
    let text = hammerlab::algos::q_learning::policy_grid(&c.grid, &r.q);
    let lines: Vec<&str> = text.lines().collect();
    // Top row first (y up): goal 1, at (4, 3), is in the top row, the start (0, 0) in the bottom one.
    assert!(lines[1].contains('1') && lines[lines.len() - 3].starts_with("|S"), "{text}");
    let legend = lines.last().unwrap();
    for part in ["y up", "S: the start", "a tie", "· all four tie", "1, 2: the goals"] {
        assert!(legend.contains(part), "{legend}");
    }
}

/// The run saves each scenario's Q-table; `hammerlab eval` replays the greedy
/// paths from them: where the greedy path has no ties (scenarios 1 and 2)
/// it is the run's own, return and length as in eval.csv.
#[test]
fn the_saved_tables_replay_the_greedy_paths() {
    let dir = crate::common::tmp("gridworld-ckpt");
    let out = crate::common::bin().args(["--config", "gridworld"]).arg(format!("run_dir={}", dir.display())).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again = crate::common::bin().arg("eval").arg(&dir).output().unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let re = std::fs::read_to_string(dir.join("reeval_1.csv")).unwrap();
    let re: Vec<Vec<&str>> = re.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(re.len(), 3, "one episode per scenario");
    for (i, line) in eval.lines().skip(1).take(2).enumerate() {
        // scenario,frame,step,outcome,episode_reward,episode_length,...
        let c: Vec<&str> = line.split(',').collect();
        let (reward, length): (f64, f64) = (c[4].parse().unwrap(), c[5].parse().unwrap());
        assert_eq!(re[i][1].parse::<f64>().unwrap(), reward, "scenario {}: {line}", i + 1);
        assert_eq!(re[i][3].parse::<f64>().unwrap(), length, "scenario {}: {line}", i + 1);
        assert_eq!(re[i][2] == "1" || re[i][2] == "true", c[3] != "timeout", "scenario {}", i + 1);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
