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
