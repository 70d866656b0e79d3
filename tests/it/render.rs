//! OSMesa rendering and MP4 encoding (needs ffmpeg/ffprobe and the scene).

use hammerlab::envs::expert::render_expert_video;
use hammerlab::envs::hammer::{HammerConfig, HammerEnv};
use hammerlab::sim::render::{RenderConfig, Renderer};
use hammerlab::sim::video::VideoWriter;
use std::process::Command;

fn variance(rgb: &[u8]) -> f64 {
    let n = rgb.len() as f64;
    let mean = rgb.iter().map(|&v| v as f64).sum::<f64>() / n;
    rgb.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n
}

fn ffprobe(path: &std::path::Path) -> String {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .expect("ffprobe (apt-get install ffmpeg)");
    assert!(out.status.success(), "ffprobe: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn frame_is_not_blank_and_mp4_is_valid() {
    let mut env = HammerEnv::new(&HammerConfig::default(), 0).unwrap();
    env.reset().unwrap();
    let rcfg = RenderConfig { width: 160, height: 120, ..Default::default() };
    let mut r = Renderer::new(env.model(), &rcfg).unwrap();
    let f = r.render(env.data_mut()).unwrap();
    assert_eq!(f.rgb.len(), 160 * 120 * 3);
    let v = variance(&f.rgb);
    assert!(v > 100.0, "rendered frame looks blank (variance {v})");

    // A named model camera renders too, and differs from the free camera.
    let named = RenderConfig { camera: "corner".into(), ..rcfg.clone() };
    let mut r2 = Renderer::new(env.model(), &named).unwrap();
    let g = r2.render(env.data_mut()).unwrap();
    assert!(variance(&g.rgb) > 100.0);
    assert_ne!(f.rgb, g.rgb);
    assert!(Renderer::new(env.model(), &RenderConfig { camera: "nope".into(), ..rcfg.clone() })
        .err()
        .unwrap()
        .to_string()
        .contains("nope"));

    let dir = std::env::temp_dir().join(format!("hammerlab-video-{}", std::process::id()));
    let path = dir.join("t.mp4");
    let mut w = VideoWriter::new(&path, 160, 120, 20).unwrap();
    for _ in 0..12 {
        env.step(&[0.5, 0.0, 0.0, 1.0]).unwrap();
        let f = r.render(env.data_mut()).unwrap();
        w.push(&f.rgb).unwrap();
    }
    w.finish().unwrap();
    assert_eq!(ffprobe(&path), "160,120,12");

    let cfg = HammerConfig { episode_length: 5, ..Default::default() };
    let out = dir.join("expert.mp4");
    render_expert_video(&cfg, &rcfg, 2, 0, &out).unwrap();
    assert_eq!(ffprobe(&out), "160,120,12");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn render_config_from_yaml() {
    let c: RenderConfig = serde_yaml::from_str("width: 64\nheight: 48\ncamera: corner\n").unwrap();
    assert_eq!((c.width, c.height, c.camera.as_str()), (64, 48, "corner"));
    let c: RenderConfig = serde_yaml::from_str("distance: 1.0\nshadows: true\n").unwrap();
    assert!(c.shadows && c.distance == 1.0 && c.camera == "free");
    assert!(serde_yaml::from_str::<RenderConfig>("widht: 3\n").is_err());
}

#[test]
fn render_options_work_as_documented_and_bad_ones_are_one_line() {
    use crate::common::bin;
    // The render and demos configs print like any other, with their documented keys settable.
    for (cfg, extra) in [("render", "render.camera=topview"), ("demos", "num_demos=3")] {
        let out = bin().args(["--config", cfg, extra, "--print-config"]).output().unwrap();
        assert!(out.status.success(), "{cfg}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let value = extra.split('=').nth(1).unwrap();
        assert!(text.contains(value), "{cfg}: {text}");
    }
    // A misspelt camera lists the scene's cameras; episodes=0 is refused; both exit 2 before writing.
    let out_path = std::env::temp_dir().join(format!("hl-render-{}.mp4", std::process::id()));
    let out_arg = format!("out={}", out_path.display());
    for (arg, want) in
        [("render.camera=topvew", "cameras: free, topview, corner"), ("episodes=0", "episodes: must be ≥ 1")]
    {
        let out = bin().args(["render", arg, &out_arg]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{arg}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{arg}: {err}");
        assert!(err.contains(want), "{arg}: {err}");
        assert!(!out_path.exists(), "{arg}: an MP4 was written");
    }
}

/// `hammerlab render --policy RUN_DIR` of every job that learns a policy:
/// it loads the run's checkpoint, films the run's evaluation episodes (one
/// frame at each reset and one per step, so the MP4 has Σ (length + 1)
/// frames) to the first free `videos/render_N.mp4`, and for the gridworld
/// jobs and cart-pole the episodes are `hammerlab eval`'s own (same lengths).
#[test]
fn a_trained_run_of_every_learning_job_is_filmed_from_its_checkpoint() {
    use crate::common::{bin, tmp};
    let small_hammer = ["pretrain_steps=5", "num_eval_episodes=1", "agent.hidden_dim=16", "eval_workers=1"];
    let runs: Vec<(&str, Vec<&str>, &[&str])> = vec![
        ("gridworld", vec![], &[]),
        ("dqn", vec!["env=gridworld_mines", "num_train_steps=600", "eval_every=300", "learning_starts=100", "hidden_dim=16"], &[]),
        ("tabular", vec!["num_train_steps=3000", "eval_every=1000"], &[]),
        ("a2c", vec!["episodes=12", "batch_size=50", "buffer_size=100", "test_episodes=3"], &[]),
        ("her", vec!["n_epochs=1", "n_cycles=1", "batches_per_cycle=2", "batch_size=16", "actor_hidden=[8]", "critic_hidden=[8]", "num_eval_episodes=1"], &[]),
        ("off_policy", [&["num_train_frames=200", "eval_every_frames=200", "batch_size=16", "warmup=100"][..], &small_hammer].concat(), &["render.width=160", "render.height=120"]),
        ("on_policy", [&["num_train_frames=140", "rollout_length=70", "batch_size=35", "agent.ppo_epochs=1"][..], &small_hammer].concat(), &["render.width=160", "render.height=120"]),
    ];
    for (config, args, view) in runs {
        let dir = tmp(&format!("film-{config}"));
        let out = bin().args(["--config", config]).args(&args).arg(format!("run_dir={}", dir.display())).output().unwrap();
        assert!(out.status.success(), "{config}: {}", String::from_utf8_lossy(&out.stderr));
        let lengths = |n: usize| -> Vec<usize> {
            let out = bin().args(["render", "--policy", dir.to_str().unwrap(), "episodes=2"]).args(view).output().unwrap();
            let text = String::from_utf8_lossy(&out.stdout).into_owned();
            assert!(out.status.success(), "{config}: {text}{}", String::from_utf8_lossy(&out.stderr));
            let want = dir.join(format!("videos/render_{n}.mp4"));
            assert!(text.trim_end().ends_with(&want.display().to_string()), "{config}: {text}");
            let at = text.find("lengths ").unwrap_or_else(|| panic!("{config}: {text}")) + "lengths ".len();
            let lens: Vec<usize> = text[at..].split(')').next().unwrap().split(' ').map(|l| l.parse().unwrap()).collect();
            let frames: usize = lens.iter().map(|l| l + 1).sum();
            let probed = ffprobe(&want);
            assert_eq!(probed.rsplit(',').next().unwrap(), frames.to_string(), "{config}: {probed} for lengths {lens:?}");
            lens
        };
        let first = lengths(1);
        assert_eq!(first.len(), 2, "{config}");
        // A second film never overwrites the first, and is the same episodes.
        assert_eq!(lengths(2), first, "{config}");
        assert!(dir.join("videos/render_1.mp4").is_file());
        if ["gridworld", "dqn", "tabular", "a2c"].contains(&config) {
            let out = bin().arg("eval").arg(&dir).output().unwrap();
            assert!(out.status.success(), "{config}: {}", String::from_utf8_lossy(&out.stderr));
            let re = std::fs::read_to_string(dir.join("reeval_1.csv")).unwrap();
            let evald: Vec<usize> = re.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
            assert_eq!(first[..], evald[..2], "{config}: filmed and evaluated episodes differ");
        }
        // Jobs that film from their own view refuse a camera; no run key is taken; nothing is written.
        if view.is_empty() {
            let out = bin().args(["render", "--policy", dir.to_str().unwrap(), "render.camera=corner"]).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{config}: {err}");
            assert!(err.contains(&format!("render: the {config} job films")), "{config}: {err}");
        }
        let out = bin().args(["render", "--policy", dir.to_str().unwrap(), "seed=3"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!((out.status.code(), err.trim().lines().count()), (Some(2), 1), "{config}: {err}");
        assert!(err.contains("seed: a run is filmed in its own env"), "{config}: {err}");
        assert!(!dir.join("videos/render_3.mp4").exists(), "{config}");
        let _ = std::fs::remove_dir_all(&dir);
    }
    // Not a run; a job with no policy to film.
    let out = bin().args(["render", "--policy", "/nonexistent-run"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("neither 'expert' nor a run directory"), "{err}");
    let dir = tmp("film-pi");
    let out = bin().args(["--config", "policy_iteration"]).arg(format!("run_dir={}", dir.display())).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = bin().args(["render", "--policy", dir.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no policy to film"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
