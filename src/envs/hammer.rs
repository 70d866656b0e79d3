//! Meta-World's Sawyer hammer task (hammer-v2/v3 semantics) as used by
//! CS224R HW2: action repeat 2, 50 agent steps, sparse reward = success.
//!
//! Semantics: Meta-World 3.1.1 (`sawyer_hammer_v3`, `SawyerXYZEnv`) with
//! the CS224R HW2 starter code's settings. One agent step = `action_repeat`
//! env steps; one env step = `frame_skip` `mj_step`s followed by `mj_rnePostConstraint` and `mj_forward`,
//! exactly like Meta-World's `SawyerXYZEnv.step`. Meta-World's own setting is
//! reachable through the config (see [`HammerConfig::metaworld`]).

use crate::sim::{self, Data, Model};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;

/// Hammer environment settings. `Default` is the CS224R course setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HammerConfig {
    /// MJCF scene; relative paths resolve against the CWD, then the crate root.
    pub xml: PathBuf,
    /// Env steps per agent step (course 2, Meta-World 1).
    pub action_repeat: usize,
    /// Agent steps per episode; `done` after this many (course 50, Meta-World 500).
    pub episode_length: usize,
    /// Hand (mocap) position the arm is driven to at reset (course [0.1,0.5,0.3], Meta-World [0,0.4,0.2]).
    pub hand_init: [f64; 3],
    /// Std of Gaussian noise added to `hand_init` per coordinate at each reset (course 0.03, Meta-World 0).
    pub hand_init_noise: f64,
    /// Zero-action env steps run at the end of reset (course 10, Meta-World 0).
    pub zero_steps_after_reset: usize,
    /// `mj_step`s per env step (5 in both, 0.0125 s).
    pub frame_skip: usize,
    /// End each env step with `mj_rnePostConstraint` + `mj_forward` as
    /// Meta-World does (true, default). false runs only `mj_kinematics`, which
    /// is all the observation needs: ~15 % cheaper env steps, trajectories
    /// equal up to solver rounding (MuJoCo's warm start differs at ~1e-16).
    pub forward_after_step: bool,
}

impl Default for HammerConfig {
    fn default() -> Self {
        HammerConfig {
            xml: PathBuf::from(sim::DEFAULT_SCENE),
            action_repeat: 2,
            episode_length: 50,
            hand_init: [0.1, 0.5, 0.30],
            hand_init_noise: 0.03,
            zero_steps_after_reset: 10,
            frame_skip: 5,
            forward_after_step: true,
        }
    }
}

impl HammerConfig {
    /// The hammer's spaces: 39 numbers (Meta-World's observation), 4 actions in [−1, 1].
    pub fn spaces() -> crate::envs::spaces::Spaces {
        use crate::envs::spaces::{ActionSpace, Spaces};
        Spaces { obs_dim: OBS, action: ActionSpace::unit_box(ACT), goal_dim: None }
    }

    /// Meta-World's own hammer setting: single steps, 500-step episodes,
    /// fixed hand start, no settling steps.
    pub fn metaworld() -> Self {
        HammerConfig {
            action_repeat: 1,
            episode_length: 500,
            hand_init: [0.0, 0.4, 0.2],
            hand_init_noise: 0.0,
            zero_steps_after_reset: 0,
            ..Default::default()
        }
    }

    /// `mj_step` calls of one episode, its reset included: the hand settle
    /// (`RESET_HAND_STEPS` × frame_skip), the zero-action steps after it, and
    /// episode_length × action_repeat env steps, each `frame_skip` of them.
    pub fn mj_steps_per_episode(&self) -> usize {
        let env_steps = RESET_HAND_STEPS + self.zero_steps_after_reset + self.episode_length * self.action_repeat;
        env_steps * self.frame_skip
    }

    /// Ranges of the keys (named `env.KEY`, as every job config nests them).
    pub fn validate(&self) -> std::result::Result<(), crate::error::ConfigError> {
        use crate::error::{at_least, within};
        at_least("env.action_repeat", self.action_repeat as f64, 1)?;
        at_least("env.episode_length", self.episode_length as f64, 1)?;
        at_least("env.frame_skip", self.frame_skip as f64, 1)?;
        at_least("env.zero_steps_after_reset", self.zero_steps_after_reset as f64, 0)?;
        within("env.hand_init_noise", self.hand_init_noise, "[0, inf)")?;
        for (i, v) in self.hand_init.iter().enumerate() {
            within(&format!("env.hand_init[{i}]"), *v, "(-inf, inf)")?;
        }
        Ok(())
    }
}

/// Result of one agent step.
#[derive(Debug, Clone)]
pub struct StepOut {
    pub obs: [f32; 39],
    /// 1.0 if the nail is in after the last inner env step, else 0.0.
    pub reward: f32,
    pub success: bool,
    /// Time limit reached (a truncation, not a terminal for bootstrapping).
    pub done: bool,
}

/// Weld parameters Meta-World writes into every weld (`reset_mocap_welds`).
const WELD_EQ_DATA: [f64; 11] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0];
const MOCAP_QUAT: [f64; 4] = [1.0, 0.0, 1.0, 0.0];
const MOCAP_LOW: [f64; 3] = [-0.5, 0.40, 0.05];
const MOCAP_HIGH: [f64; 3] = [0.5, 1.0, 0.5];
const HAND_LOW: [f64; 3] = [-0.525, 0.348, -0.0525];
const HAND_HIGH: [f64; 3] = [0.525, 1.025, 0.7];
/// Goal = site "goal" on the fixed box (0.24, 0.85, 0) + (0, -0.11, 0.11).
pub const GOAL: [f64; 3] = [0.24, 0.74, 0.11];

/// Observation and action sizes (also `HammerEnv::OBS_DIM`, `HammerEnv::ACT_DIM`).
pub const OBS: usize = 39;
pub const ACT: usize = 4;
const RESET_HAND_STEPS: usize = 50;
/// qpos/qvel address of the hammer's free joint (after the 9 arm+gripper dofs).
const HAMMER_QPOS: usize = 9;
const HAMMER_QVEL: usize = 9;
const SUCCESS_NAIL_QPOS: f64 = 0.09;

struct Ids {
    hand: usize,
    rightclaw: usize,
    leftclaw: usize,
    hammer: usize,
    nail: usize,
    mocap: usize,
    nail_qpos: usize,
}

pub struct HammerEnv {
    cfg: HammerConfig,
    model: Arc<Model>,
    data: Data,
    ids: Ids,
    rng: ChaCha8Rng,
    prev: [f64; 18],
    t: usize,
    warnings_seen: u64,
    physics: std::time::Duration,
}

impl HammerEnv {
    pub const OBS_DIM: usize = 39;
    pub const ACT_DIM: usize = 4;

    /// Loads the scene and prepares the weld (Meta-World's `SawyerXYZEnv`); share the result
    /// across envs and threads with [`HammerEnv::with_model`].
    pub fn load_model(cfg: &HammerConfig) -> Result<Arc<Model>> {
        let path = sim::resolve_path(&cfg.xml);
        if !path.exists() {
            bail!("hammer scene {} not found: run 'make assets' (assets/fetch.sh)", path.display());
        }
        let mut model = Model::from_xml(&path)?;
        prepare_welds(&mut model);
        Ok(Arc::new(model))
    }

    pub fn new(cfg: &HammerConfig, seed: u64) -> Result<Self> {
        Self::with_model(Self::load_model(cfg)?, cfg, seed)
    }

    /// Builds an env on a shared model. The model's welds must carry
    /// Meta-World's parameters (as [`HammerEnv::load_model`] leaves them);
    /// a model not shared yet is prepared here.
    pub fn with_model(mut model: Arc<Model>, cfg: &HammerConfig, seed: u64) -> Result<Self> {
        cfg.validate().context("hammer env config")?;
        if let Some(m) = Arc::get_mut(&mut model) {
            prepare_welds(m);
        }
        for i in 0..model.neq() {
            if model.eq_is_weld(i) && model.eq_data(i) != WELD_EQ_DATA {
                bail!("shared model's weld {i} is not prepared: load it with HammerEnv::load_model");
            }
        }
        if model.nq() != 17 || model.nv() != 16 || model.nu() != 2 {
            bail!("not the hammer scene: nq {} nv {} nu {} (expected 17, 16, 2)", model.nq(), model.nv(), model.nu());
        }
        let mocap_body = model.body_id("mocap")?;
        let ids = Ids {
            hand: model.body_id("hand")?,
            rightclaw: model.body_id("rightclaw")?,
            leftclaw: model.body_id("leftclaw")?,
            hammer: model.body_id("hammer")?,
            nail: model.body_id("nail_link")?,
            mocap: model.body_mocapid(mocap_body).context("body \"mocap\" is not a mocap body")?,
            nail_qpos: model.jnt_qposadr(model.joint_id("NailSlideJoint")?),
        };
        let data = Data::new(&model)?;
        Ok(HammerEnv {
            cfg: cfg.clone(),
            model,
            data,
            ids,
            rng: ChaCha8Rng::seed_from_u64(seed),
            prev: [0.0; 18],
            t: 0,
            warnings_seen: 0,
            physics: std::time::Duration::ZERO,
        })
    }

    pub fn config(&self) -> &HammerConfig {
        &self.cfg
    }
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }
    pub fn data(&self) -> &Data {
        &self.data
    }
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    /// The env's RNG (resets draw from it).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }
    /// Replace the env's RNG (to replay a recorded episode, see [`crate::envs::recorded::EpisodeRecord`]).
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }
    /// Agent steps taken in this episode.
    pub fn t(&self) -> usize {
        self.t
    }
    /// MuJoCo warnings seen so far (each is also reported once on stderr).
    pub fn warnings_seen(&self) -> u64 {
        self.warnings_seen
    }

    /// Wall time spent inside `mj_step` during agent steps (not resets) so far.
    pub fn physics_time(&self) -> std::time::Duration {
        self.physics
    }

    /// Nail driven in: `NailSlideJoint` qpos > 0.09.
    pub fn success(&self) -> bool {
        self.data.qpos()[self.ids.nail_qpos] > SUCCESS_NAIL_QPOS
    }

    /// Starts an episode; randomness continues the env's seeded stream.
    pub fn reset(&mut self) -> Result<[f32; 39]> {
        let d = &mut self.data;
        d.reset()?;
        let mut hand = self.cfg.hand_init;
        for h in hand.iter_mut() {
            let n: f64 = self.rng.sample(StandardNormal);
            *h += self.cfg.hand_init_noise * n;
        }
        for _ in 0..RESET_HAND_STEPS {
            d.set_mocap_pos(self.ids.mocap, hand);
            d.set_mocap_quat(self.ids.mocap, MOCAP_QUAT);
            d.ctrl_mut().copy_from_slice(&[-1.0, 1.0]);
            d.step_n(self.cfg.frame_skip)?;
            d.rne_post_constraint()?;
        }
        let hammer = [self.rng.gen_range(-0.1..0.1), self.rng.gen_range(0.4..0.5), 0.0];
        d.qpos_mut()[HAMMER_QPOS..HAMMER_QPOS + 3].copy_from_slice(&hammer);
        d.qvel_mut()[HAMMER_QVEL..HAMMER_QVEL + 6].fill(0.0);
        d.forward()?;
        let physics = self.physics;
        for _ in 0..self.cfg.zero_steps_after_reset {
            self.env_step(&[0.0; 4])?;
        }
        self.physics = physics;
        self.check_warnings();
        self.t = 0;
        let cur = self.current18();
        self.prev = cur;
        Ok(self.compose(&cur))
    }

    /// One agent step: `action_repeat` env steps with the same action.
    pub fn step(&mut self, action: &[f32; 4]) -> Result<StepOut> {
        if self.t >= self.cfg.episode_length {
            bail!("hammer episode is over ({} steps): call reset", self.t);
        }
        if action.iter().any(|a| !a.is_finite()) {
            bail!("non-finite action {action:?}");
        }
        let a = action.map(f64::from);
        let mut obs = [0.0; 39];
        for _ in 0..self.cfg.action_repeat {
            obs = self.env_step(&a)?;
        }
        self.check_warnings();
        self.t += 1;
        let success = self.success();
        Ok(StepOut { obs, reward: if success { 1.0 } else { 0.0 }, success, done: self.t >= self.cfg.episode_length })
    }

    /// Meta-World's `SawyerXYZEnv.step` without reward: move the mocap,
    /// drive the fingers, simulate `frame_skip` substeps, observe.
    fn env_step(&mut self, a: &[f64; 4]) -> Result<[f32; 39]> {
        let d = &mut self.data;
        let mut pos = d.mocap_pos(self.ids.mocap);
        for k in 0..3 {
            pos[k] = (pos[k] + a[k].clamp(-1.0, 1.0) / 100.0).clamp(MOCAP_LOW[k], MOCAP_HIGH[k]);
        }
        d.set_mocap_pos(self.ids.mocap, pos);
        d.set_mocap_quat(self.ids.mocap, MOCAP_QUAT);
        d.ctrl_mut().copy_from_slice(&[a[3], -a[3]]);
        let start = std::time::Instant::now();
        d.step_n(self.cfg.frame_skip)?;
        self.physics += start.elapsed();
        if self.cfg.forward_after_step {
            d.rne_post_constraint()?;
            d.forward()?;
        } else {
            d.kinematics()?;
        }
        let cur = self.current18();
        let obs = self.compose(&cur);
        self.prev = cur;
        Ok(obs)
    }

    /// Hand xyz, gripper opening, hammer xyz+quat, nail xyz+quat (unclipped).
    fn current18(&self) -> [f64; 18] {
        let d = &self.data;
        let mut o = [0.0; 18];
        o[0..3].copy_from_slice(&d.xpos(self.ids.hand));
        let (r, l) = (d.xpos(self.ids.rightclaw), d.xpos(self.ids.leftclaw));
        let gap = ((r[0] - l[0]).powi(2) + (r[1] - l[1]).powi(2) + (r[2] - l[2]).powi(2)).sqrt();
        o[3] = (gap / 0.1).clamp(0.0, 1.0);
        o[4..7].copy_from_slice(&d.xpos(self.ids.hammer));
        o[7..11].copy_from_slice(&d.xquat(self.ids.hammer));
        o[11..14].copy_from_slice(&d.xpos(self.ids.nail));
        o[14..18].copy_from_slice(&d.xquat(self.ids.nail));
        o
    }

    /// [current, previous, goal], clipped like Meta-World's observation space.
    fn compose(&self, cur: &[f64; 18]) -> [f32; 39] {
        let mut obs = [0.0f32; 39];
        for (block, src) in [(0, cur), (18, &self.prev)] {
            for i in 0..18 {
                let v = match i {
                    0..=2 => src[i].clamp(HAND_LOW[i], HAND_HIGH[i]),
                    3 => src[i].clamp(-1.0, 1.0),
                    _ => src[i],
                };
                obs[block + i] = v as f32;
            }
        }
        for k in 0..3 {
            obs[36 + k] = GOAL[k] as f32;
        }
        obs
    }

    fn check_warnings(&mut self) {
        let w = self.data.warnings();
        if w.is_empty() {
            return;
        }
        if self.warnings_seen == 0 {
            let list: Vec<String> = w.iter().map(|w| w.to_string()).collect();
            eprintln!(
                "hammerlab: MuJoCo warning in the hammer env ({}): {} (further warnings are counted silently)",
                list.join(", "),
                Data::last_warning_text()
            );
        }
        self.warnings_seen += w.iter().map(|w| w.count as u64).sum::<u64>();
        self.data.clear_warnings();
    }
}

fn prepare_welds(model: &mut Model) {
    for i in 0..model.neq() {
        if model.eq_is_weld(i) {
            model.eq_data_mut(i).copy_from_slice(&WELD_EQ_DATA);
        }
    }
}

/// `hammerlab trace` for hammer configs: reset an env seeded `seed`, then one
/// CSV row per action (4 numbers in [−1, 1] a line): observation, reward,
/// success, truncated (the time limit).
pub fn trace(cfg: &HammerConfig, seed: u64, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    use crate::logging::out_line;
    let mut env = HammerEnv::new(cfg, seed)?;
    let obs = env.reset()?;
    let head: Vec<String> = (0..39).map(|i| format!("obs_{i}")).collect();
    out_line(&format!("step,{},reward,success,terminated,truncated", head.join(",")))?;
    let row = |t: usize, obs: &[f32; 39], tail: &str| {
        let cells: Vec<String> = obs.iter().map(|v| format!("{v:?}")).collect();
        out_line(&format!("{t},{},{tail}", cells.join(",")))
    };
    row(0, &obs, ",,0,0")?;
    for (line, a) in actions {
        let action: [f32; 4] = match a.as_slice() {
            [x, y, z, g] if a.iter().all(|v| v.is_finite()) => [*x as f32, *y as f32, *z as f32, *g as f32],
            _ => {
                return Err(crate::error::ConfigError::new(format!(
                    "actions line {line}: {a:?} is not a hammer action (4 finite numbers)"
                ))
                .into())
            }
        };
        let out = env.step(&action).map_err(|e| anyhow::anyhow!("actions line {line}: {e}"))?;
        row(env.t(), &out.obs, &format!("{:?},{},0,{}", out.reward, u8::from(out.success), u8::from(out.done)))?;
        if out.done {
            break;
        }
    }
    Ok(())
}
