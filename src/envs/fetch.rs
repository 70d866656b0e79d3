//! The Fetch robot's goal-conditioned tasks (Gymnasium-Robotics 1.4.2
//! semantics: `gymnasium_robotics/envs/fetch/` and its `assets/fetch/*.xml`) on MuJoCo 2.2.2: `fetch_reach` (move the gripper to a
//! goal in the air) and `fetch_push` (push a block to a goal on the table).
//!
//! - Setup, once per env: the slides and (push) the block at their initial
//!   qpos, every weld's relative pose cleared, the mocap put at the grip site +
//!   (−0.498, 0.005, −0.431 + extra height) with quaternion (1, 0, 1, 0), 10 ×
//!   20 `mj_step`; the grip position then is the centre of the goal box
//!   (2.2.2, reach: (1.34185502, 0.74910051, 0.53470695)).
//! - Reset: `mj_resetData`, the recorded time/qpos/qvel, (push) the block at
//!   grip xy + U(−0.15, 0.15)² at least 0.1 away, `mj_forward`; then the goal:
//!   reach: grip + U(−0.15, 0.15)³; push: grip xy + U(−0.15, 0.15)², on the table.
//! - Step(a): a clipped to [−1, 1]; the mocap takes the gripper link's pose,
//!   plus 0.05·a[0..3] in position and (1, 0, 1, 0) in quaternion; a[3] (the
//!   gripper) is ignored: both tasks block the gripper; 20 `mj_step`; finger
//!   qpos := 0; `mj_forward`. 50 steps, then truncated; never terminated.
//! - Observation (reach 10, push 25; velocities × dt = 0.04): grip position,
//!   [block position, block − grip], finger qpos (right, left), [block Euler
//!   angles, block linear velocity − grip's, block angular velocity], grip
//!   linear velocity, finger qvel. Achieved goal: the grip (reach) or the block
//!   (push) position. Reward −1 while ‖achieved − desired‖ > 0.05, else 0
//!   ([`compute_reward`], a pure function HER calls on relabelled goals).

use crate::error::{require, ConfigError};

use crate::sim::{resolve_path, Data, Model};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// Actions: dx, dy, dz of the gripper (× 0.05 m) and the (ignored) gripper command.
pub const ACT_DIM: usize = 4;
/// Goals are 3-D positions.
pub const GOAL_DIM: usize = 3;
/// Simulator steps per env step (timestep 0.002 s: 25 Hz control).
pub const N_SUBSTEPS: usize = 20;

/// Which Fetch task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FetchTask {
    FetchReach,
    FetchPush,
}

impl FetchTask {
    pub fn name(self) -> &'static str {
        match self {
            FetchTask::FetchReach => "fetch_reach",
            FetchTask::FetchPush => "fetch_push",
        }
    }
    /// The scene, relative to the repository root.
    pub fn scene(self) -> &'static str {
        match self {
            FetchTask::FetchReach => "assets/fetch/fetch/reach.xml",
            FetchTask::FetchPush => "assets/fetch/fetch/push.xml",
        }
    }
    pub fn obs_dim(self) -> usize {
        match self {
            FetchTask::FetchReach => 10,
            FetchTask::FetchPush => 25,
        }
    }
    fn has_object(self) -> bool {
        self == FetchTask::FetchPush
    }
    /// Gymnasium-Robotics' `gripper_extra_height`.
    fn extra_height(self) -> f64 {
        match self {
            FetchTask::FetchReach => 0.2,
            FetchTask::FetchPush => 0.0,
        }
    }
}

/// `env:` of the HER configs (`cfgs/env/fetch_reach.yaml`, `fetch_push.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FetchConfig {
    /// `fetch_reach` or `fetch_push`.
    pub name: FetchTask,
    /// Steps before the episode is truncated (Gymnasium: 50).
    pub max_episode_steps: usize,
    /// Success when ‖achieved − desired‖ < this (metres; Gymnasium: 0.05).
    pub distance_threshold: f64,
    /// Half-width of the goal box around the initial grip (Gymnasium: 0.15).
    pub target_range: f64,
    /// Half-width of the block's start box (push; Gymnasium: 0.15).
    pub obj_range: f64,
}

impl FetchConfig {
    /// The task's spaces: its observation, 3-number goals beside it, 4 actions in [−1, 1].
    pub fn spaces(&self) -> crate::envs::spaces::Spaces {
        use crate::envs::spaces::{ActionSpace, Spaces};
        Spaces { obs_dim: self.name.obs_dim(), action: ActionSpace::unit_box(ACT_DIM), goal_dim: Some(GOAL_DIM) }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        // Metres.
        crate::error::at_least("env.max_episode_steps", self.max_episode_steps as f64, 1)?;
        crate::error::within("env.distance_threshold", self.distance_threshold, "(0, inf)")?;
        crate::error::within("env.target_range", self.target_range, "[0, inf)")?;
        crate::error::within("env.obj_range", self.obj_range, "[0, inf)")?;
        // Push places the block ≥ 0.1 from the grip inside the box: the box must allow it.
        let ok = self.name != FetchTask::FetchPush || self.obj_range * std::f64::consts::SQRT_2 > 0.1;
        require(ok, "env.obj_range", "must be > 0.0708 for fetch_push (the block starts ≥ 0.1 from the gripper)")
    }
}

/// ‖a − b‖.
pub fn goal_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt()
}

/// The sparse reward of reaching `desired` with `achieved`: −1 if farther than
/// `threshold`, else 0. Pure: HER recomputes it for relabelled goals.
pub fn compute_reward(achieved: &[f32], desired: &[f32], threshold: f64) -> f32 {
    if (goal_distance(achieved, desired) as f64) > threshold {
        -1.0
    } else {
        0.0
    }
}

/// One observation of a goal-conditioned env.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalObs {
    pub observation: Vec<f32>,
    pub achieved_goal: [f32; GOAL_DIM],
    pub desired_goal: [f32; GOAL_DIM],
}

/// What one step returns.
#[derive(Debug, Clone)]
pub struct FetchStep {
    pub obs: GoalObs,
    pub reward: f32,
    pub success: bool,
    /// The time limit was reached (never terminated).
    pub truncated: bool,
}

#[derive(Debug, Clone)]
struct Ids {
    grip_site: usize,
    gripper_body: usize,
    mocap: usize,
    finger_qpos: [usize; 2],
    finger_dof: [usize; 2],
    object_site: Option<usize>,
    object_qpos: Option<usize>,
    target_site: usize,
}

/// A Fetch task on its own `Data`.
pub struct FetchEnv {
    cfg: FetchConfig,
    data: Data,
    ids: Ids,
    init_time: f64,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    initial_grip: [f64; 3],
    /// The block's height on the table after setup (push goals lie there).
    height_offset: f64,
    goal: [f64; 3],
    rng: ChaCha8Rng,
    t: usize,
}

/// Loads a task's scene; a missing asset is one line naming it and the fix.
pub fn load_model(task: FetchTask) -> Result<Arc<Model>> {
    let path = resolve_path(Path::new(task.scene()));
    if !path.exists() {
        bail!("{} scene {} not found: run 'make assets' (assets/fetch.sh)", task.name(), path.display());
    }
    let mut model = Model::from_xml(&path)?;
    // Gymnasium's reset_mocap_welds: every weld's relative pose cleared, so the
    // gripper link is pulled onto the mocap itself.
    for i in 0..model.neq() {
        if model.eq_is_weld(i) {
            model.eq_data_mut(i)[..7].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        }
    }
    Ok(Arc::new(model))
}

impl FetchEnv {
    pub fn new(cfg: &FetchConfig, seed: u64) -> Result<Self> {
        Self::with_model(load_model(cfg.name)?, cfg, seed)
    }

    /// An env on an already loaded model (from [`load_model`] of the same task).
    pub fn with_model(model: Arc<Model>, cfg: &FetchConfig, seed: u64) -> Result<Self> {
        let task = cfg.name;
        let joint = |n: &str| model.joint_id(n).with_context(|| format!("{} scene", task.name()));
        let fingers = [joint("robot0:r_gripper_finger_joint")?, joint("robot0:l_gripper_finger_joint")?];
        let gripper_body = model.body_id("robot0:gripper_link")?;
        let mocap_body = model.body_id("robot0:mocap")?;
        let Some(mocap) = model.body_mocapid(mocap_body) else { bail!("robot0:mocap is not a mocap body") };
        let ids = Ids {
            grip_site: model.site_id("robot0:grip")?,
            gripper_body,
            mocap,
            finger_qpos: fingers.map(|j| model.jnt_qposadr(j)),
            finger_dof: fingers.map(|j| model.jnt_dofadr(j)),
            object_site: if task.has_object() { Some(model.site_id("object0")?) } else { None },
            object_qpos: if task.has_object() { Some(model.jnt_qposadr(joint("object0:joint")?)) } else { None },
            target_site: model.site_id("target0")?,
        };
        let mut data = Data::new(&model)?;
        // _env_setup: initial qpos, forward, mocap above the table, 10 env steps of settling.
        let slides = match task {
            FetchTask::FetchReach => [0.4049, 0.48, 0.0],
            FetchTask::FetchPush => [0.405, 0.48, 0.0],
        };
        for (name, v) in ["robot0:slide0", "robot0:slide1", "robot0:slide2"].iter().zip(slides) {
            let a = model.jnt_qposadr(joint(name)?);
            data.qpos_mut()[a] = v;
        }
        if let Some(a) = ids.object_qpos {
            data.qpos_mut()[a..a + 7].copy_from_slice(&[1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0]);
        }
        data.forward()?;
        let grip = data.site_xpos(ids.grip_site);
        let target = [grip[0] - 0.498, grip[1] + 0.005, grip[2] - 0.431 + task.extra_height()];
        data.set_mocap_pos(mocap, target);
        data.set_mocap_quat(mocap, [1.0, 0.0, 1.0, 0.0]);
        for _ in 0..10 {
            data.step_n(N_SUBSTEPS)?;
        }
        let warn = data.warnings();
        if !warn.is_empty() {
            bail!("{} setup: MuJoCo warnings {:?}", task.name(), warn);
        }
        let initial_grip = data.site_xpos(ids.grip_site);
        let height_offset = ids.object_site.map(|s| data.site_xpos(s)[2]).unwrap_or(0.0);
        let (init_time, init_qpos, init_qvel) = (data.time(), data.qpos().to_vec(), data.qvel().to_vec());
        let mut env = FetchEnv {
            cfg: cfg.clone(),
            data,
            ids,
            init_time,
            init_qpos,
            init_qvel,
            initial_grip,
            height_offset,
            goal: initial_grip,
            rng: ChaCha8Rng::seed_from_u64(seed),
            t: 0,
        };
        env.reset()?;
        Ok(env)
    }

    pub fn config(&self) -> &FetchConfig {
        &self.cfg
    }
    pub fn task(&self) -> FetchTask {
        self.cfg.name
    }
    pub fn data(&self) -> &Data {
        &self.data
    }
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    pub fn model(&self) -> &Arc<Model> {
        self.data.model()
    }
    /// The grip site's position after setup: the centre of the goal box.
    pub fn initial_grip(&self) -> [f64; 3] {
        self.initial_grip
    }
    pub fn goal(&self) -> [f64; 3] {
        self.goal
    }
    /// The RNG of the goals and block positions.
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }
    /// Steps since the last reset.
    pub fn t(&self) -> usize {
        self.t
    }
    pub fn grip_pos(&self) -> [f64; 3] {
        self.data.site_xpos(self.ids.grip_site)
    }
    /// The block's position (push), else None.
    pub fn object_pos(&self) -> Option<[f64; 3]> {
        self.ids.object_site.map(|s| self.data.site_xpos(s))
    }

    /// A new episode: the block (push) and the goal drawn from this env's RNG.
    pub fn reset(&mut self) -> Result<GoalObs> {
        self.data.reset()?;
        self.data.set_time(self.init_time);
        self.data.qpos_mut().copy_from_slice(&self.init_qpos);
        self.data.qvel_mut().copy_from_slice(&self.init_qvel);
        let g = self.initial_grip;
        if let Some(a) = self.ids.object_qpos {
            let mut xy = [g[0], g[1]];
            while ((xy[0] - g[0]).powi(2) + (xy[1] - g[1]).powi(2)).sqrt() < 0.1 {
                let r = self.cfg.obj_range;
                xy = [g[0] + self.rng.gen_range(-r..=r), g[1] + self.rng.gen_range(-r..=r)];
            }
            self.data.qpos_mut()[a..a + 2].copy_from_slice(&xy);
        }
        self.data.forward()?;
        let r = self.cfg.target_range;
        let mut goal = g;
        for v in &mut goal {
            *v += if r > 0.0 { self.rng.gen_range(-r..=r) } else { 0.0 };
        }
        if self.cfg.name.has_object() {
            goal[2] = self.height_offset;
        }
        self.goal = goal;
        self.t = 0;
        Ok(self.observe())
    }

    /// Sets the goal by hand (tests, `trace`).
    pub fn set_goal(&mut self, goal: [f64; 3]) -> GoalObs {
        self.goal = goal;
        self.observe()
    }

    pub fn step(&mut self, action: &[f32]) -> Result<FetchStep> {
        if action.len() != ACT_DIM {
            bail!("fetch action has {} values, expected {ACT_DIM}", action.len());
        }
        if action.iter().any(|a| !a.is_finite()) {
            bail!("fetch action {action:?} is not finite");
        }
        let a: Vec<f64> = action.iter().map(|&v| f64::from(v.clamp(-1.0, 1.0))).collect();
        let (mocap, body) = (self.ids.mocap, self.ids.gripper_body);
        let (p, q) = (self.data.xpos(body), self.data.xquat(body));
        self.data.set_mocap_pos(mocap, [p[0] + 0.05 * a[0], p[1] + 0.05 * a[1], p[2] + 0.05 * a[2]]);
        self.data.set_mocap_quat(mocap, [q[0] + 1.0, q[1], q[2] + 1.0, q[3]]);
        self.data.step_n(N_SUBSTEPS)?;
        for &i in &self.ids.finger_qpos {
            self.data.qpos_mut()[i] = 0.0;
        }
        self.data.forward()?;
        self.t += 1;
        let obs = self.observe();
        let reward = compute_reward(&obs.achieved_goal, &obs.desired_goal, self.cfg.distance_threshold);
        let success = (goal_distance(&obs.achieved_goal, &obs.desired_goal) as f64) < self.cfg.distance_threshold;
        Ok(FetchStep { obs, reward, success, truncated: self.t >= self.cfg.max_episode_steps })
    }

    /// Site linear (and angular) velocity: Jacobian · qvel.
    fn site_vel(&self, site: usize) -> ([f64; 3], [f64; 3]) {
        let (jp, jr) = self.data.jac_site(site);
        let qvel = self.data.qvel();
        let nv = qvel.len();
        let mul = |j: &[f64]| -> [f64; 3] {
            let mut out = [0.0; 3];
            for (r, o) in out.iter_mut().enumerate() {
                *o = j[r * nv..(r + 1) * nv].iter().zip(qvel).map(|(a, b)| a * b).sum();
            }
            out
        };
        (mul(&jp), mul(&jr))
    }

    fn observe(&self) -> GoalObs {
        let dt = self.data.model().timestep() * N_SUBSTEPS as f64;
        let grip = self.grip_pos();
        let (gv, _) = self.site_vel(self.ids.grip_site);
        let grip_velp = gv.map(|v| v * dt);
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let fingers = self.ids.finger_qpos.map(|i| qpos[i]);
        let finger_vel = self.ids.finger_dof.map(|i| qvel[i] * dt);
        let mut o: Vec<f64> = Vec::with_capacity(self.cfg.name.obs_dim());
        o.extend(grip);
        let achieved = if let Some(site) = self.ids.object_site {
            let pos = self.data.site_xpos(site);
            let rot = mat2euler(&self.data.site_xmat(site));
            let (vp, vr) = self.site_vel(site);
            o.extend(pos);
            o.extend((0..3).map(|i| pos[i] - grip[i]));
            o.extend(fingers);
            o.extend(rot);
            o.extend((0..3).map(|i| vp[i] * dt - grip_velp[i]));
            o.extend(vr.map(|v| v * dt));
            pos
        } else {
            o.extend(fingers);
            grip
        };
        o.extend(grip_velp);
        o.extend(finger_vel);
        debug_assert_eq!(o.len(), self.cfg.name.obs_dim());
        GoalObs {
            observation: o.iter().map(|&v| v as f32).collect(),
            achieved_goal: achieved.map(|v| v as f32),
            desired_goal: self.goal.map(|v| v as f32),
        }
    }

    /// Puts the `target0` site at the goal in the derived positions, so a frame
    /// rendered now draws the goal (no effect on the physics: the next step
    /// recomputes site positions).
    pub fn show_goal(&mut self) {
        let site = self.ids.target_site;
        self.data.set_site_xpos(site, self.goal);
    }
}

/// Between episodes (where HER snapshots) an env is its RNG: the next reset
/// draws from it and rebuilds everything else.
impl crate::snapshot::Resumable for FetchEnv {
    fn save_state(&self, st: &mut crate::snapshot::State, key: &str) -> Result<()> {
        self.rng.save_state(st, key)
    }
    fn load_state(&mut self, st: &crate::snapshot::State, key: &str) -> Result<()> {
        self.rng.load_state(st, key)
    }
}

/// Gymnasium-Robotics' `mat2euler` of a row-major 3×3 rotation matrix.
pub fn mat2euler(m: &[f64; 9]) -> [f64; 3] {
    let at = |r: usize, c: usize| m[3 * r + c];
    let cy = (at(2, 2) * at(2, 2) + at(1, 2) * at(1, 2)).sqrt();
    if cy > f64::EPSILON * 4.0 {
        [-at(1, 2).atan2(at(2, 2)), -(-at(0, 2)).atan2(cy), -at(0, 1).atan2(at(0, 0))]
    } else {
        [0.0, -(-at(0, 2)).atan2(cy), -(-at(1, 0)).atan2(at(1, 1))]
    }
}

/// The scripted P-controller for reach: a = clip(k·(goal − grip)/0.05), gripper 0.
pub fn reach_controller(obs: &GoalObs, gain: f32) -> [f32; ACT_DIM] {
    let mut a = [0.0; ACT_DIM];
    for i in 0..3 {
        a[i] = (gain * (obs.desired_goal[i] - obs.achieved_goal[i]) / 0.05).clamp(-1.0, 1.0);
    }
    a
}

/// `hammerlab trace` for Fetch: one row per action (4 numbers; 3 are padded with 0).
pub fn trace(cfg: &FetchConfig, seed: u64, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    use crate::logging::out_line;
    let mut env = FetchEnv::new(cfg, seed)?;
    let obs = env.reset()?;
    let has_obj = cfg.name.has_object();
    let obj_cols = if has_obj { ",obj_x,obj_y,obj_z" } else { "" };
    out_line(&format!("step,grip_x,grip_y,grip_z{obj_cols},goal_x,goal_y,goal_z,distance,reward,success,truncated"))?;
    let row = |t: usize, env: &FetchEnv, obs: &GoalObs, tail: String| {
        let g = env.grip_pos();
        let obj = env.object_pos().map(|p| format!(",{},{},{}", p[0], p[1], p[2])).unwrap_or_default();
        let goal = env.goal();
        let d = goal_distance(&obs.achieved_goal, &obs.desired_goal);
        out_line(&format!("{t},{},{},{}{obj},{},{},{},{d}{tail}", g[0], g[1], g[2], goal[0], goal[1], goal[2]))
    };
    row(0, &env, &obs, ",,,".into())?;
    for (line, a) in actions {
        let mut act = [0f32; ACT_DIM];
        if a.len() != 3 && a.len() != ACT_DIM {
            let msg =
                format!("actions line {line}: {} values, a Fetch action is 3 or 4 numbers (dx dy dz [grip])", a.len());
            return Err(ConfigError::new(msg).into());
        }
        for (i, v) in a.iter().enumerate() {
            act[i] = *v as f32;
        }
        let s = env.step(&act)?;
        row(env.t(), &env, &s.obs, format!(",{},{},{}", s.reward, u8::from(s.success), u8::from(s.truncated)))?;
        if s.truncated {
            break;
        }
    }
    Ok(())
}
