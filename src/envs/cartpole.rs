//! Cart-pole with Gymnasium's `CartPole` dynamics exactly (Gymnasium
//! `envs/classic_control/cartpole.py`, the same as gym 0.25's): f64 state, f32
//! observation, explicit Euler on the pre-step values, strict thresholds,
//! reward 1 on every step (the terminating one included), and resets to
//! U(−0.05, 0.05)⁴ drawn from the env's own seeded RNG.
//!
//! The time limit (`max_steps`: 200 for CartPole-v0, the CSCI699 notebook's;
//! 500 for v1) truncates an episode as Gymnasium's `TimeLimit` wrapper does:
//! `truncated` is set on step `max_steps` whether or not the pole fell on that
//! same step, so a fall on the last allowed step reports both flags.

use anyhow::{bail, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub const GRAVITY: f64 = 9.8;
pub const MASS_CART: f64 = 1.0;
pub const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_POLE + MASS_CART;
/// Half the pole's length.
pub const LENGTH: f64 = 0.5;
const POLEMASS_LENGTH: f64 = MASS_POLE * LENGTH;
pub const FORCE_MAG: f64 = 10.0;
/// Seconds per step.
pub const TAU: f64 = 0.02;
pub const X_THRESHOLD: f64 = 2.4;
/// 12 degrees.
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;

/// `env:` of the cart-pole configs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CartPoleConfig {
    /// Steps before an episode is truncated (v0: 200, v1: 500).
    pub max_steps: usize,
    /// Start every episode from this (x, ẋ, θ, θ̇) instead of a random reset.
    #[serde(default)]
    pub init_state: Option<[f64; 4]>,
}

impl CartPoleConfig {
    /// Cart-pole's spaces: 4 numbers (x, ẋ, θ, θ̇), actions 0 (push left) and 1 (push right).
    pub fn spaces() -> crate::envs::spaces::Spaces {
        use crate::envs::spaces::{ActionSpace, Spaces};
        Spaces { obs_dim: 4, action: ActionSpace::Discrete(CartPole::NUM_ACTIONS), goal_dim: None }
    }

    pub fn validate(&self) -> std::result::Result<(), crate::error::ConfigError> {
        crate::error::at_least("env.max_steps", self.max_steps as f64, 1)?;
        let ok = self.init_state.is_none_or(|s| s.iter().all(|v| v.is_finite()));
        crate::error::require(ok, "env.init_state", "must be four finite numbers")
    }
}

/// One step's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub obs: [f32; 4],
    pub reward: f32,
    /// The pole fell or the cart left the track.
    pub terminated: bool,
    /// The time limit was reached (`t ≥ max_steps`), whatever `terminated` says.
    pub truncated: bool,
}

/// Gymnasium's update of (x, ẋ, θ, θ̇) under `action` (1 pushes right, 0 left),
/// in its order of operations.
pub fn dynamics(state: [f64; 4], action: usize) -> [f64; 4] {
    let [x, x_dot, theta, theta_dot] = state;
    let force = if action == 1 { FORCE_MAG } else { -FORCE_MAG };
    let (costheta, sintheta) = (theta.cos(), theta.sin());
    let temp = (force + POLEMASS_LENGTH * (theta_dot * theta_dot) * sintheta) / TOTAL_MASS;
    let thetaacc = (GRAVITY * sintheta - costheta * temp)
        / (LENGTH * (4.0 / 3.0 - MASS_POLE * (costheta * costheta) / TOTAL_MASS));
    let xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS;
    [x + TAU * x_dot, x_dot + TAU * xacc, theta + TAU * theta_dot, theta_dot + TAU * thetaacc]
}

/// Outside the track or past 12° (strictly).
pub fn is_terminal(s: &[f64; 4]) -> bool {
    s[0] < -X_THRESHOLD || s[0] > X_THRESHOLD || s[2] < -THETA_THRESHOLD || s[2] > THETA_THRESHOLD
}

pub struct CartPole {
    cfg: CartPoleConfig,
    state: [f64; 4],
    rng: ChaCha8Rng,
    t: usize,
    ended: bool,
}

impl CartPole {
    pub const OBS_DIM: usize = 4;
    pub const NUM_ACTIONS: usize = 2;

    /// An env whose resets draw from `seed`; call [`CartPole::reset`] first.
    pub fn new(cfg: &CartPoleConfig, seed: u64) -> Self {
        CartPole { cfg: cfg.clone(), state: [0.0; 4], rng: ChaCha8Rng::seed_from_u64(seed), t: 0, ended: true }
    }

    pub fn reset(&mut self) -> [f32; 4] {
        self.state = match self.cfg.init_state {
            Some(s) => s,
            None => std::array::from_fn(|_| self.rng.gen_range(-0.05..0.05)),
        };
        (self.t, self.ended) = (0, false);
        self.obs()
    }

    /// Put the simulator at `state` (mid-episode, step count kept).
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
        self.ended = false;
    }

    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    pub fn obs(&self) -> [f32; 4] {
        self.state.map(|v| v as f32)
    }

    /// Steps taken in this episode.
    pub fn t(&self) -> usize {
        self.t
    }

    /// The time limit (`env.max_steps`).
    pub fn max_steps(&self) -> usize {
        self.cfg.max_steps
    }

    pub fn step(&mut self, action: usize) -> Result<Step> {
        if action >= Self::NUM_ACTIONS {
            bail!("cart-pole action {action}: must be 0 (push left) or 1 (push right)");
        }
        if self.ended {
            bail!("cart-pole stepped after its episode ended (reset first)");
        }
        self.state = dynamics(self.state, action);
        self.t += 1;
        let terminated = is_terminal(&self.state);
        let truncated = self.t >= self.cfg.max_steps;
        self.ended = terminated || truncated;
        Ok(Step { obs: self.obs(), reward: 1.0, terminated, truncated })
    }

    /// An RGB frame (`width × height × 3`): track, cart and pole, Gymnasium's layout.
    pub fn render(&self, width: usize, height: usize) -> Vec<u8> {
        let mut img = vec![255u8; width * height * 3];
        let scale = width as f64 / (2.0 * X_THRESHOLD);
        let track_y = height as f64 * 0.7;
        let cart_x = self.state[0] * scale + width as f64 / 2.0;
        let mut put = |x: f64, y: f64, rgb: [u8; 3]| {
            if x >= 0.0 && y >= 0.0 && (x as usize) < width && (y as usize) < height {
                let i = ((y as usize) * width + x as usize) * 3;
                img[i..i + 3].copy_from_slice(&rgb);
            }
        };
        for x in 0..width {
            put(x as f64, track_y, [0, 0, 0]);
        }
        let (cw, ch) = (50.0 * width as f64 / 600.0, 30.0 * width as f64 / 600.0);
        for dy in 0..ch as usize {
            for dx in 0..cw as usize {
                put(cart_x - cw / 2.0 + dx as f64, track_y - ch / 2.0 + dy as f64, [0, 0, 0]);
            }
        }
        let (pole_len, pole_w) = (scale * 2.0 * LENGTH, 10.0 * width as f64 / 600.0);
        let (s, c) = (self.state[2].sin(), self.state[2].cos());
        let steps = (pole_len * 2.0) as usize;
        for k in 0..steps {
            let along = pole_len * k as f64 / steps as f64;
            for w in 0..pole_w as usize {
                let off = w as f64 - pole_w / 2.0;
                put(cart_x + along * s + off * c, track_y - ch / 4.0 - along * c + off * s, [202, 152, 101]);
            }
        }
        img
    }
}

/// `hammerlab trace` for cart-pole configs: reset (`env.init_state` or the
/// seeded draw), then one row per action.
pub fn trace(cfg: &CartPoleConfig, seed: u64, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    use crate::logging::out_line;
    let mut env = CartPole::new(cfg, seed);
    env.reset();
    out_line("step,x,x_dot,theta,theta_dot,reward,terminated,truncated")?;
    let state = env.state();
    out_line(&format!("0,{:?},{:?},{:?},{:?},,0,0", state[0], state[1], state[2], state[3]))?;
    for (line, a) in actions {
        let action = match a.as_slice() {
            [v] if *v == 0.0 || *v == 1.0 => *v as usize,
            _ => {
                return Err(crate::error::ConfigError::new(format!(
                    "actions line {line}: {a:?} is not a cart-pole action (one number, 0 or 1)"
                ))
                .into())
            }
        };
        let out = env.step(action).map_err(|e| anyhow::anyhow!("actions line {line}: {e}"))?;
        let s = env.state();
        out_line(&format!(
            "{},{:?},{:?},{:?},{:?},{:?},{},{}",
            env.t(),
            s[0],
            s[1],
            s[2],
            s[3],
            out.reward,
            u8::from(out.terminated),
            u8::from(out.truncated)
        ))?;
        if out.terminated || out.truncated {
            break;
        }
    }
    Ok(())
}
