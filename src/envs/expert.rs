//! Scripted expert for the hammer task: Meta-World's `SawyerHammerV3Policy`
//! (Meta-World 3.1.1 `metaworld/policies`), a P-controller on the hand position plus a grip rule.
//! Actions are not clipped (as in the course demos); the env clips.

use crate::envs::hammer::{HammerConfig, HammerEnv};
use crate::base::npz::{save_demo, Demo};
use crate::sim::render::{RenderConfig, Renderer};
use crate::sim::video::VideoWriter;
use anyhow::{ensure, Context, Result};
use std::path::{Path, PathBuf};

/// Grasp point on the hammer handle relative to the hammer body.
const PUCK_OFFSET: [f64; 3] = [-0.04, 0.0, -0.01];
/// Where the hand drives the hammer head into the nail.
const G: [f64; 3] = [0.05, 0.71, 0.16];

pub fn expert_action(obs: &[f32; 39]) -> [f32; 4] {
    let hand = [obs[0] as f64, obs[1] as f64, obs[2] as f64];
    let puck = [obs[4] as f64 + PUCK_OFFSET[0], obs[5] as f64 + PUCK_OFFSET[1], obs[6] as f64 + PUCK_OFFSET[2]];
    let xy = ((hand[0] - puck[0]).powi(2) + (hand[1] - puck[1]).powi(2)).sqrt();
    let dz = (hand[2] - puck[2]).abs();
    let desired = if xy > 0.04 {
        [puck[0], puck[1], puck[2] + 0.1]
    } else if dz > 0.05 && puck[2] < 0.03 {
        [puck[0], puck[1], puck[2] + 0.03]
    } else if ((hand[0] - G[0]).powi(2) + (hand[2] - G[2]).powi(2)).sqrt() > 0.02 {
        [G[0], hand[1], G[2]]
    } else {
        G
    };
    let grip = if xy > 0.04 || dz > 0.1 { 0.0 } else { 0.8 };
    [
        (10.0 * (desired[0] - hand[0])) as f32,
        (10.0 * (desired[1] - hand[1])) as f32,
        (10.0 * (desired[2] - hand[2])) as f32,
        grip,
    ]
}

/// Runs the expert in `cfg` (the course setting by default) and writes
/// `num_demos` successful episodes, each truncated at its first success, as
/// `out_dir/demo_{k}_{len}.npz` (the course demos' layout). One env seeded with `seed` plays
/// episode after episode (resets continue its random stream); failed
/// episodes are skipped. Existing `demo_*.npz` in `out_dir` are removed first.
pub fn write_demos(cfg: &HammerConfig, num_demos: usize, seed: u64, out_dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    for old in crate::base::npz::demo_files(out_dir)? {
        if old.file_name().is_some_and(|n| n.to_string_lossy().starts_with("demo_")) {
            std::fs::remove_file(&old).with_context(|| format!("removing {}", old.display()))?;
        }
    }
    let mut env = HammerEnv::new(cfg, seed)?;
    let mut written = Vec::new();
    let max_episodes = 10 * num_demos + 10;
    for _ in 0..max_episodes {
        if written.len() == num_demos {
            break;
        }
        let mut obs = env.reset()?;
        // DrQ-v2 / course layout: row 0 is the reset (zero action, reward 0);
        // row t > 0 holds the observation reached by action t from row t − 1.
        let mut demo = Demo { obs: vec![obs], act: vec![[0.0; 4]], rew: vec![0.0], discount: vec![1.0] };
        loop {
            let act = expert_action(&obs);
            let out = env.step(&act)?;
            demo.obs.push(out.obs);
            demo.act.push(act);
            demo.rew.push(out.reward);
            demo.discount.push(1.0);
            obs = out.obs;
            if out.success {
                let path = out_dir.join(format!("demo_{}_{}.npz", written.len(), demo.len()));
                save_demo(&path, &demo)?;
                written.push(path);
                break;
            }
            if out.done {
                break;
            }
        }
    }
    ensure!(written.len() == num_demos, "expert succeeded in only {} of {max_episodes} episodes", written.len());
    Ok(written)
}

/// Renders `episodes` expert episodes in `cfg` (one frame at reset and one
/// per agent step, played back in real time) into one MP4 at `out`.
/// Rendering happens on the calling thread (OSMesa contexts are per thread).
pub fn render_expert_video(
    cfg: &HammerConfig,
    rcfg: &RenderConfig,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    let mut env = HammerEnv::new(cfg, seed)?;
    let mut renderer = Renderer::new(env.model(), rcfg)?;
    let agent_dt = env.model().timestep() * (cfg.frame_skip * cfg.action_repeat) as f64;
    let fps = (1.0 / agent_dt).round().max(1.0) as u32;
    let mut video = VideoWriter::new(out, rcfg.width, rcfg.height, fps)?;
    let mut frame = vec![0u8; rcfg.width * rcfg.height * 3];
    for _ in 0..episodes {
        let mut obs = env.reset()?;
        renderer.render_into(env.data_mut(), &mut frame)?;
        video.push(&frame)?;
        loop {
            let step = env.step(&expert_action(&obs))?;
            obs = step.obs;
            renderer.render_into(env.data_mut(), &mut frame)?;
            video.push(&frame)?;
            if step.done {
                break;
            }
        }
    }
    video.finish()?;
    Ok(())
}
