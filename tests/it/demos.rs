//! Demo files: `.npz` round trip, and the committed `demos/` are exactly what
//! `write_demos` generates (course setting, seed 1).
//! Regenerate them with `HAMMERLAB_WRITE_DEMOS=1 cargo test --release --test it demos::`.

use hammerlab::envs::expert::write_demos;
use hammerlab::envs::hammer::HammerConfig;
use hammerlab::base::npz::{self, load_demos, Demo};
use std::path::Path;

pub const DEMO_SEED: u64 = 1;

#[test]
fn npz_round_trip() {
    let dir = std::env::temp_dir().join(format!("hammerlab-npz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let demo = Demo {
        obs: (0..3).map(|i| std::array::from_fn(|j| (i * 39 + j) as f32 * 0.5)).collect(),
        act: (0..3).map(|i| [i as f32, -1.5, 2.0, 0.8]).collect(),
        rew: vec![0.0, 0.0, 1.0],
        discount: vec![1.0; 3],
    };
    let p = dir.join("demo_0_3.npz");
    npz::save_demo(&p, &demo).unwrap();
    assert_eq!(npz::load_demo(&p).unwrap(), demo);
    let all = npz::read_npz(&p).unwrap();
    assert_eq!(all["observation"].shape, vec![3, 39]);
    assert_eq!(all["reward"].shape, vec![3, 1]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn committed_demos_match_generator() {
    let cfg = HammerConfig::default();
    let repo_demos = Path::new(env!("CARGO_MANIFEST_DIR")).join("demos");
    if std::env::var_os("HAMMERLAB_WRITE_DEMOS").is_some() {
        write_demos(&cfg, 20, DEMO_SEED, &repo_demos).unwrap();
    }
    let dir = std::env::temp_dir().join(format!("hammerlab-demos-{}", std::process::id()));
    let files = write_demos(&cfg, 20, DEMO_SEED, &dir).unwrap();
    assert_eq!(files.len(), 20);
    let fresh = load_demos(&dir).unwrap();
    let committed = load_demos(&repo_demos).expect("committed demos/ (see this file's header)");
    assert_eq!(committed.len(), 20);
    let lens: Vec<usize> = committed.iter().map(|d| d.len()).collect();
    eprintln!("demo lengths: {lens:?}");
    for (d, f) in committed.iter().zip(&fresh) {
        assert_eq!(d, f, "committed demos differ from a fresh generation");
        let l = d.len();
        assert!(l > 1 && l <= cfg.episode_length + 1);
        assert_eq!(d.act[0], [0.0; 4], "row 0 is the reset row");
        assert!(d.rew[..l - 1].iter().all(|&r| r == 0.0) && d.rew[l - 1] == 1.0);
        assert!(d.discount.iter().all(|&x| x == 1.0));
    }
    let names: Vec<String> = npz::demo_files(&repo_demos)
        .unwrap()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for (k, (name, l)) in names.iter().zip(&lens).enumerate() {
        assert_eq!(name, &format!("demo_{k}_{l}.npz"));
    }
    std::fs::remove_dir_all(&dir).ok();
}
