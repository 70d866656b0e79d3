//! The Hydra-like config layer: composition, overrides, type errors, suggestions.

use hammerlab::algos::q_learning::QLearningConfig;
use hammerlab::config::{compose, lookup, typed};
use serde_yaml::Value;
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hl-cfg-{}-{:?}", std::process::id(), std::thread::current().id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("env")).unwrap();
    std::fs::write(dir.join("env/hammer.yaml"), "action_repeat: 2\nepisode_length: 50\nhand_init: [0.1, 0.5, 0.3]\n")
        .unwrap();
    std::fs::write(
        dir.join("env/metaworld.yaml"),
        "action_repeat: 1\nepisode_length: 500\nhand_init: [0.0, 0.4, 0.2]\n",
    )
    .unwrap();
    std::fs::write(dir.join("common.yaml"), "seed: 1\nagent: {lr: 0.001, hidden_dim: 256}\n").unwrap();
    std::fs::write(
        dir.join("job.yaml"),
        "defaults:\n  - common\n  - env: hammer\n  - _self_\njob: test\nagent:\n  lr: 0.0001\n  num_critics: 2\nutd: 1\nname: base\n",
    )
    .unwrap();
    dir
}

fn ov(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn defaults_compose_in_order_self_last() {
    let dir = fixture();
    let c = compose(&dir, "job", &[]).unwrap();
    // _self_ after common: the file's own lr wins, common's hidden_dim stays.
    assert_eq!(lookup(&c.tree, "agent.lr"), Some(&Value::from(0.0001)));
    assert_eq!(lookup(&c.tree, "agent.hidden_dim"), Some(&Value::from(256)));
    assert_eq!(lookup(&c.tree, "env.action_repeat"), Some(&Value::from(2)));
    assert_eq!(lookup(&c.tree, "seed"), Some(&Value::from(1)));
    assert!(lookup(&c.tree, "defaults").is_none());
}

#[test]
fn group_choice_override_swaps_the_file() {
    let dir = fixture();
    let c = compose(&dir, "job", &ov(&["env=metaworld"])).unwrap();
    assert_eq!(lookup(&c.tree, "env.episode_length"), Some(&Value::from(500)));
    let e = compose(&dir, "job", &ov(&["env=nope"])).unwrap_err();
    assert!(e.message.contains("nope") && e.message.contains("metaworld"), "{e}");
}

#[test]
fn nested_override_and_yaml_values() {
    let dir = fixture();
    let c =
        compose(&dir, "job", &ov(&["agent.num_critics=10", "utd=5", "env.hand_init=[0, 0.4, 0.2]", "name=7"])).unwrap();
    assert_eq!(lookup(&c.tree, "agent.num_critics"), Some(&Value::from(10)));
    assert_eq!(lookup(&c.tree, "utd"), Some(&Value::from(5)));
    assert_eq!(lookup(&c.tree, "env.hand_init.1"), Some(&Value::from(0.4)));
    // A number given for a string key is that text.
    assert_eq!(lookup(&c.tree, "name"), Some(&Value::from("7")));
}

#[test]
fn plus_adds_and_tilde_deletes() {
    let dir = fixture();
    let c = compose(&dir, "job", &ov(&["+agent.dropout=0.1", "~utd"])).unwrap();
    assert_eq!(lookup(&c.tree, "agent.dropout"), Some(&Value::from(0.1)));
    assert!(lookup(&c.tree, "utd").is_none());
    let e = compose(&dir, "job", &ov(&["+utd=3"])).unwrap_err();
    assert!(e.message.contains("already exists"), "{e}");
    let e = compose(&dir, "job", &ov(&["~agent.nothing"])).unwrap_err();
    assert!(e.message.contains("agent.nothing"), "{e}");
    let c = compose(&dir, "job", &ov(&["++utd=3", "++fresh=1"])).unwrap();
    assert_eq!(lookup(&c.tree, "utd"), Some(&Value::from(3)));
    assert_eq!(lookup(&c.tree, "fresh"), Some(&Value::from(1)));
}

#[test]
fn unknown_key_suggests_the_closest() {
    let dir = fixture();
    let e = compose(&dir, "job", &ov(&["agent.num_critic=10"])).unwrap_err();
    assert!(e.message.contains("unknown key 'agent.num_critic'"), "{e}");
    assert!(e.message.contains("agent.num_critics"), "{e}");
    assert!(!e.to_string().contains('\n'));
}

/// A key of another job for the same concept (length, discount) is answered
/// with this job's key; `+key` is suggested only where adding can work (a new
/// entry of a table of mappings), never for a key the job's config refuses.
#[test]
fn a_key_of_another_job_names_this_jobs_key() {
    let cfgs = Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs");
    for (config, key, want) in [
        ("a2c", "num_train_frames=100", "the run's length is 'episodes' in this config"),
        ("her", "num_train_steps=100", "the run's length is 'n_epochs' in this config"),
        ("dqn", "episodes=3", "the run's length is 'num_train_steps' in this config"),
        ("off_policy", "gamma=0.9", "the discount is 'discount' in this config"),
        ("on_policy", "gamma=0.9", "the discount is 'agent.gamma' in this config"),
        ("dqn", "discount=0.9", "the discount is 'gamma' in this config"),
    ] {
        let e = compose(&cfgs, config, &ov(&[key])).unwrap_err().to_string();
        assert!(e.contains(want), "{config} {key}: {e}");
        assert!(!e.contains('+'), "{config} {key}: {e}");
    }
    let e = compose(&cfgs, "off_policy", &ov(&["agent.num_critic=3"])).unwrap_err().to_string();
    assert!(e.contains("agent.num_critics") && !e.contains('+'), "{e}");
    let e = compose(&cfgs, "gridworld", &ov(&["scenarios.4.r_step=1"])).unwrap_err().to_string();
    assert!(e.contains("(use +scenarios.4={...} to add a new entry)"), "{e}");
}

#[test]
fn wrong_type_names_key_expected_and_value() {
    let dir = fixture();
    let e = compose(&dir, "job", &ov(&["agent.lr=fast"])).unwrap_err();
    assert!(e.message.contains("agent.lr") && e.message.contains("number") && e.message.contains("fast"), "{e}");
    let e = compose(&dir, "job", &ov(&["utd=2.5"])).unwrap_err();
    assert!(e.message.contains("utd") && e.message.contains("integer"), "{e}");
    let e = compose(&dir, "job", &ov(&["agent=3"])).unwrap_err();
    assert!(e.message.contains("mapping"), "{e}");
}

#[test]
fn missing_config_lists_the_available_ones() {
    let dir = fixture();
    let e = compose(&dir, "nosuch", &[]).unwrap_err();
    assert!(e.message.contains("nosuch") && e.message.contains("job"), "{e}");
    let e = compose(&dir, "job", &ov(&["noequals"])).unwrap_err();
    assert!(e.message.contains("noequals"), "{e}");
}

fn repo_cfgs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs")
}

#[test]
fn typed_struct_rejects_unknown_fields_and_bad_types() {
    let dir = repo_cfgs();
    let c = compose(&dir, "gridworld", &ov(&["+bogus=1"])).unwrap();
    let e = typed::<QLearningConfig>(&c.tree).unwrap_err();
    assert!(e.message.contains("bogus"), "{e}");
    let c = compose(&dir, "gridworld", &ov(&["++alpha=high"])).unwrap();
    let e = typed::<QLearningConfig>(&c.tree).unwrap_err();
    assert!(e.message.contains("alpha"), "{e}");
}

#[test]
fn print_config_round_trips() {
    let dir = repo_cfgs();
    let c = compose(&dir, "gridworld", &ov(&["alpha=0.3", "scenario=2"])).unwrap();
    let first: QLearningConfig = c.typed().unwrap();
    let tmp = std::env::temp_dir().join(format!("hl-roundtrip-{}.yaml", std::process::id()));
    std::fs::write(&tmp, c.to_yaml()).unwrap();
    let again = compose(&dir, tmp.to_str().unwrap(), &[]).unwrap();
    let second: QLearningConfig = again.typed().unwrap();
    assert_eq!(first, second);
    assert_eq!(second.alpha, 0.3);
    std::fs::remove_file(tmp).unwrap();
}

#[test]
fn demos_config_regenerates_the_committed_demos() {
    // `make demos` must write what tests/it/demos.rs checks: course env, seed 1.
    let c: hammerlab::cli::commands::DemosConfig = compose(&repo_cfgs(), "demos", &[]).unwrap().typed().unwrap();
    assert_eq!(c.seed, 1);
    assert_eq!(c.env, hammerlab::envs::hammer::HammerConfig::default());
    assert_eq!(c.num_demos, 20);
}

#[test]
fn composed_keys_keep_the_files_order() {
    // Every shipped config (but those extending another): its top-level keys
    // come out in the order the file writes them.
    let cfgs = crate::common::root().join("cfgs");
    for entry in std::fs::read_dir(&cfgs).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "yaml") {
            continue;
        }
        let raw: Value = serde_yaml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        // A config that extends another (`- her` in its defaults) keeps that one's order for the keys it overrides.
        let extends =
            raw["defaults"].as_sequence().is_some_and(|d| d.iter().any(|i| i.as_str().is_some_and(|s| s != "_self_")));
        if extends {
            continue;
        }
        let own: Vec<String> = raw
            .as_mapping()
            .unwrap()
            .keys()
            .filter_map(|k| k.as_str())
            .filter(|k| *k != "defaults")
            .map(String::from)
            .collect();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let composed = compose(&cfgs, &name, &[]).unwrap();
        let keys: Vec<String> = composed
            .tree
            .as_mapping()
            .unwrap()
            .keys()
            .filter_map(|k| k.as_str())
            .map(String::from)
            .filter(|k| own.contains(k))
            .collect();
        assert_eq!(keys, own, "{name}");
    }
}

/// A `cfgs/` in the working directory lies over the shipped one: its names
/// win (a top-level config, a group option), the rest is read from the
/// shipped `cfgs/`, defaults lists included; `--print-config` names the file.
#[test]
fn a_local_cfgs_folder_adds_to_and_overrides_the_shipped_one() {
    use crate::common::{bin, tmp};
    let cwd = tmp("local-cfgs");
    std::fs::create_dir_all(cwd.join("cfgs/env")).unwrap();
    // A new config extending a shipped one.
    std::fs::write(cwd.join("cfgs/mygrid.yaml"), "# my grid\ndefaults:\n  - gridworld\n  - _self_\nalpha: 0.3\n")
        .unwrap();
    // A shipped name: this one wins.
    let grid = std::fs::read_to_string(repo_cfgs().join("gridworld.yaml")).unwrap();
    assert!(grid.contains("gamma: 0.98"));
    std::fs::write(cwd.join("cfgs/gridworld.yaml"), grid.replace("gamma: 0.98", "gamma: 0.5")).unwrap();
    // A group option of the shipped off_policy's defaults list.
    let hammer = std::fs::read_to_string(repo_cfgs().join("env/hammer.yaml")).unwrap();
    std::fs::write(cwd.join("cfgs/env/hammer.yaml"), hammer.replace("action_repeat: 2", "action_repeat: 3")).unwrap();
    let print = |name: &str| {
        let out = bin().current_dir(&cwd).args(["--config", name, "--print-config"]).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).unwrap();
        let v: serde_yaml::Value =
            serde_yaml::from_str(&text).unwrap_or_else(|e| panic!("{name}: not YAML ({e}):\n{text}"));
        (text.lines().next().unwrap_or("").to_string(), v)
    };
    let local = std::fs::canonicalize(cwd.join("cfgs")).unwrap();
    let shipped = repo_cfgs();
    let (from, v) = print("mygrid");
    assert_eq!(from, format!("# from {}", local.join("mygrid.yaml").display()));
    // Its defaults' `gridworld` is the local one (found in ./cfgs first).
    assert_eq!(v["gamma"], serde_yaml::Value::from(0.5));
    assert_eq!(v["alpha"], serde_yaml::Value::from(0.3));
    let (from, v) = print("off_policy");
    assert_eq!(from, format!("# from {}", shipped.join("off_policy.yaml").display()));
    assert_eq!(v["env"]["action_repeat"], serde_yaml::Value::from(3));
    assert_eq!(v["agent"]["num_critics"], serde_yaml::Value::from(2));
    let (_, v) = print("her");
    assert_eq!(v["env"]["name"], serde_yaml::Value::from("fetch_reach"));
    // Names from both are listed.
    let out = bin().current_dir(&cwd).arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("mygrid") && text.contains("off_policy"), "{text}");
    let _ = std::fs::remove_dir_all(&cwd);
}
