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
