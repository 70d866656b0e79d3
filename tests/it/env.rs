//! Hammer env: physics health, observation layout, expert success,
//! determinism. Needs the scene (`make assets`).

use hammerlab::envs::expert::expert_action;
use hammerlab::envs::hammer::{HammerConfig, HammerEnv, GOAL};
use hammerlab::sim::{self, Data, Model};
use rand::{Rng, SeedableRng};
use std::sync::Arc;

fn scene() -> std::path::PathBuf {
    let p = sim::asset_path();
    assert!(p.exists(), "hammer scene missing at {}: run 'make assets' (assets/fetch.sh)", p.display());
    p
}

#[test]
fn scene_loads_and_steps_without_warnings() {
    let model = Arc::new(Model::from_xml(scene()).expect("load scene"));
    assert_eq!((model.nq(), model.nv(), model.nu(), model.nmocap(), model.ncam()), (17, 16, 2, 1, 7));
    assert!((model.timestep() - 0.0025).abs() < 1e-12);
    let mut data = Data::new(&model).unwrap();
    data.forward().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let steps = (1.0 / model.timestep()).round() as usize;
    let mocap = model.body_mocapid(model.body_id("mocap").unwrap()).unwrap();
    for i in 0..steps {
        if i % 5 == 0 {
            let mut p = data.mocap_pos(mocap);
            for v in p.iter_mut() {
                *v += rng.gen_range(-0.01..0.01);
            }
            data.set_mocap_pos(mocap, p);
            let g: f64 = rng.gen_range(-1.0..1.0);
            data.ctrl_mut().copy_from_slice(&[g, -g]);
        }
        data.step().unwrap();
    }
    assert!((data.time() - 1.0).abs() < 1e-9);
    assert_eq!(data.warnings(), vec![], "MuJoCo warnings during 1 s of random actions");

    // The env too: 1 s = 80 env steps = 40 agent steps of random actions.
    drop(data); // releases its model handle so the env may prepare the welds
    let mut env = HammerEnv::with_model(model, &HammerConfig::default(), 0).unwrap();
    env.reset().unwrap();
    for _ in 0..40 {
        let a: [f32; 4] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        env.step(&a).unwrap();
    }
    assert_eq!(env.warnings_seen(), 0);
}

#[test]
fn missing_and_invalid_xml_carry_mujoco_message() {
    let err = Model::from_xml("/nonexistent/hammer.xml").err().expect("missing file must fail").to_string();
    assert!(err.contains("/nonexistent/hammer.xml"), "{err}");
    assert!(err.to_lowercase().contains("file"), "expected MuJoCo's message, got: {err}");

    let dir = std::env::temp_dir().join(format!("hammerlab-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><geom type=\"sphere\" size=\"oops\"/></worldbody></mujoco>").unwrap();
    let err = Model::from_xml(&bad).err().expect("bad MJCF must fail").to_string();
    assert!(err.contains("MuJoCo could not load"), "{err}");
    assert!(err.to_lowercase().contains("size") || err.to_lowercase().contains("attribute"), "{err}");
    std::fs::remove_dir_all(&dir).ok();

    let m = Model::from_xml(scene()).unwrap();
    let e = m.body_id("no_such_body").unwrap_err().to_string();
    assert!(e.contains("no_such_body") && e.contains("body"), "{e}");
}

#[test]
fn observation_layout() {
    for cfg in [HammerConfig::default(), HammerConfig::metaworld()] {
        let mut env = HammerEnv::new(&cfg, 7).unwrap();
        let obs = env.reset().unwrap();
        assert_eq!(obs.len(), HammerEnv::OBS_DIM);
        for k in 0..3 {
            assert!((obs[36 + k] as f64 - GOAL[k]).abs() < 1e-6, "goal {:?}", &obs[36..]);
        }
        assert_eq!(obs[0..18], obs[18..36], "previous-frame block right after reset");
        let nail = [0.24, 0.64, 0.11];
        for k in 0..3 {
            assert!((obs[11 + k] as f64 - nail[k]).abs() < 1e-3, "nail at rest {:?}", &obs[11..14]);
        }
        assert!((0.0..=1.0).contains(&obs[3]));
        let out = env.step(&[0.0; 4]).unwrap();
        assert_eq!(out.obs[36..], obs[36..]);
        assert!(!out.success && out.reward == 0.0);
    }
}

fn expert_success_rate(cfg: &HammerConfig, episodes: u64) -> (f64, f64) {
    let model = HammerEnv::load_model(cfg).unwrap();
    let mut wins = 0;
    let mut first = Vec::new();
    for ep in 0..episodes {
        let mut env = HammerEnv::with_model(model.clone(), cfg, 1000 + ep).unwrap();
        let mut obs = env.reset().unwrap();
        let mut first_success = None;
        loop {
            let out = env.step(&expert_action(&obs)).unwrap();
            obs = out.obs;
            if out.success && first_success.is_none() {
                first_success = Some(env.t());
            }
            if out.done {
                wins += out.success as u32;
                break;
            }
        }
        first.extend(first_success.map(|t| t as f64));
    }
    let mean_first = first.iter().sum::<f64>() / first.len().max(1) as f64;
    (wins as f64 / episodes as f64, mean_first)
}

#[test]
fn expert_solves_course_setting() {
    let (rate, mean_first) = expert_success_rate(&HammerConfig::default(), 100);
    eprintln!("expert, course setting: final-step success {rate:.2}, mean first-success step {mean_first:.1}");
    assert!(rate >= 0.90, "expert final-step success {rate}");
}

#[test]
fn expert_solves_metaworld_setting() {
    let (rate, mean_first) = expert_success_rate(&HammerConfig::metaworld(), 100);
    eprintln!("expert, Meta-World setting: final-step success {rate:.2}, mean first-success step {mean_first:.1}");
    assert!(rate >= 0.98, "expert final-step success {rate}");
}

fn stream(seed: u64) -> Vec<[f32; 39]> {
    let mut env = HammerEnv::new(&HammerConfig::default(), seed).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let mut out = Vec::new();
    for _ in 0..2 {
        out.push(env.reset().unwrap());
        for _ in 0..10 {
            let a: [f32; 4] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            out.push(env.step(&a).unwrap().obs);
        }
    }
    out
}

#[test]
fn same_seed_same_stream_different_seed_differs() {
    let (a, b, c) = (stream(5), stream(5), stream(6));
    let bits = |s: &Vec<[f32; 39]>| s.iter().flat_map(|o| o.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
    // Successive resets continue the stream: the second episode starts elsewhere.
    assert_ne!(a[0][4..7], a[11][4..7]);
}

#[test]
fn env_is_send_and_model_shares_across_threads() {
    fn send<T: Send>() {}
    send::<HammerEnv>();
    let cfg = HammerConfig::default();
    let model = HammerEnv::load_model(&cfg).unwrap();
    let handles: Vec<_> = (0..2)
        .map(|i| {
            let (m, c) = (model.clone(), cfg.clone());
            std::thread::spawn(move || {
                let mut env = HammerEnv::with_model(m, &c, i).unwrap();
                env.reset().unwrap();
                env.step(&[0.5, 0.0, 0.0, 0.0]).unwrap().obs
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
}

#[test]
fn kinematics_only_mode_tracks_full_forward() {
    // Not bit-identical (the solver's warm start differs at rounding level),
    // but the trajectories must agree closely and give the same outcomes.
    for base in [HammerConfig::default(), HammerConfig::metaworld()] {
        let model = HammerEnv::load_model(&base).unwrap();
        let fast_cfg = HammerConfig { forward_after_step: false, ..base.clone() };
        let mut fast = HammerEnv::with_model(model.clone(), &fast_cfg, 11).unwrap();
        let mut full = HammerEnv::with_model(model, &base, 11).unwrap();
        let mut worst = 0.0f32;
        for _ in 0..5 {
            let (mut a, mut b) = (fast.reset().unwrap(), full.reset().unwrap());
            let mut outcome = (false, false);
            for _ in 0..base.episode_length.min(150) {
                let (x, y) = (fast.step(&expert_action(&a)).unwrap(), full.step(&expert_action(&b)).unwrap());
                a = x.obs;
                b = y.obs;
                worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(worst, f32::max);
                outcome = (x.success, y.success);
            }
            assert_eq!(outcome.0, outcome.1);
        }
        eprintln!("forward_after_step=false vs true: max |obs diff| {worst:e}");
        assert!(worst < 1e-3, "max |obs diff| {worst}");
    }
}

#[test]
fn hammer_config_keys_and_presets() {
    let c: HammerConfig = serde_yaml::from_str("action_repeat: 1\nepisode_length: 500\n").unwrap();
    assert_eq!((c.action_repeat, c.episode_length, c.frame_skip), (1, 500, 5));
    assert_eq!(c.hand_init, [0.1, 0.5, 0.30]);
    let e = serde_yaml::from_str::<HammerConfig>("action_reapet: 1\n").unwrap_err().to_string();
    assert!(e.contains("action_reapet"), "{e}");
    let mw = HammerConfig::metaworld();
    assert_eq!((mw.hand_init, mw.hand_init_noise, mw.zero_steps_after_reset), ([0.0, 0.4, 0.2], 0.0, 0));
    let bad = HammerConfig { xml: "/nonexistent/scene.xml".into(), ..Default::default() };
    let e = HammerEnv::new(&bad, 0).err().unwrap().to_string();
    assert!(e.contains("make assets"), "{e}");
}
