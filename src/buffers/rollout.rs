//! PPO rollout storage, GAE and the clipped surrogate (CS224R 2026 P2: the handout's
//! Problem 2 and the course's starter code).
//!
//! A rollout is `rollout_length` agent steps that may span several episodes.
//! For each step t it stores obs, action, log π_old(a|s), reward, V(s_t),
//! V(s_{t+1}) (the bootstrap value of the *next* observation, taken before any
//! reset, so a time-limited episode still bootstraps from its last observation)
//! and the flags below.

use candle_core::{bail, Device, Result, Tensor};
use rand::seq::SliceRandom;
use rand::Rng;

/// GAE exactly as the course handout: backwards over t,
/// δ_t = r_t + γ(1−d_t)V(s_{t+1}) − V(s_t), A_t = δ_t + γλ(1−d_t)A_{t+1},
/// returns = A + V. Returns (advantages, returns).
pub fn compute_gae(
    rewards: &[f32],
    values: &[f32],
    next_values: &[f32],
    dones: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    compute_gae_split(rewards, values, next_values, dones, dones, gamma, lambda)
}

/// GAE with the two roles of `done` separated: `terminals[t]` = 1 stops the
/// bootstrap in δ_t (a true terminal), `episode_ends[t]` = 1 stops the
/// recursion (any episode boundary, time limits included). The hammer task has
/// no terminal: pass `terminals = 0`, `episode_ends = 1` at time limits.
/// With both equal to `dones` this is [`compute_gae`].
pub fn compute_gae_split(
    rewards: &[f32],
    values: &[f32],
    next_values: &[f32],
    terminals: &[f32],
    episode_ends: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert!(
        values.len() == n && next_values.len() == n && terminals.len() == n && episode_ends.len() == n,
        "compute_gae: all inputs must have the rollout's length"
    );
    let mut adv = vec![0f32; n];
    let mut next_adv = 0f32;
    for t in (0..n).rev() {
        let delta = rewards[t] + gamma * (1.0 - terminals[t]) * next_values[t] - values[t];
        next_adv = delta + gamma * lambda * (1.0 - episode_ends[t]) * next_adv;
        adv[t] = next_adv;
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// Clipped surrogate loss −mean(min(ρ·A, clip(ρ, 1−ε, 1+ε)·A)); ρ, A `[B]` or `[B, 1]`.
pub fn ppo_clip_loss(ratio: &Tensor, adv: &Tensor, eps: f64) -> Result<Tensor> {
    let unclipped = (ratio * adv)?;
    let clipped = (ratio.clamp(1.0 - eps, 1.0 + eps)? * adv)?;
    unclipped.minimum(&clipped)?.mean_all()?.neg()
}

/// A PPO minibatch, `B` rows.
pub struct RolloutBatch {
    /// `[B, obs_dim]`
    pub obs: Tensor,
    /// `[B, act_dim]`
    pub act: Tensor,
    /// log π_old(a|s) summed over action dims, `[B, 1]`
    pub log_prob: Tensor,
    /// `[B, 1]`
    pub adv: Tensor,
    /// `[B, 1]`
    pub ret: Tensor,
}

/// Fixed-length PPO rollout; fill with `push`, then `finish` computes GAE.
pub struct RolloutBuffer {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    log_prob: Vec<f32>,
    rew: Vec<f32>,
    value: Vec<f32>,
    next_value: Vec<f32>,
    terminal: Vec<f32>,
    episode_end: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
}

/// One agent step for [`RolloutBuffer::push`].
pub struct RolloutStep<'a> {
    pub obs: &'a [f32],
    pub act: &'a [f32],
    pub log_prob: f32,
    pub rew: f32,
    /// V(s_t)
    pub value: f32,
    /// V(s_{t+1}) of the observation the step led to (before any reset)
    pub next_value: f32,
    /// s_{t+1} is a true terminal (never for the hammer task)
    pub terminal: bool,
    /// the episode ended at this step (terminal or time limit)
    pub episode_end: bool,
}

impl RolloutBuffer {
    pub fn new(obs_dim: usize, act_dim: usize, rollout_length: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            capacity: rollout_length,
            obs: Vec::with_capacity(rollout_length * obs_dim),
            act: Vec::with_capacity(rollout_length * act_dim),
            log_prob: Vec::with_capacity(rollout_length),
            rew: Vec::with_capacity(rollout_length),
            value: Vec::with_capacity(rollout_length),
            next_value: Vec::with_capacity(rollout_length),
            terminal: Vec::with_capacity(rollout_length),
            episode_end: Vec::with_capacity(rollout_length),
            adv: Vec::new(),
            ret: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.rew.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rew.is_empty()
    }

    /// Stored rewards, one per step.
    pub fn rewards(&self) -> &[f32] {
        &self.rew
    }

    /// Advantages after [`RolloutBuffer::finish`] (normalised once
    /// [`RolloutBuffer::normalize_advantages`] ran).
    pub fn advantages(&self) -> &[f32] {
        &self.adv
    }

    /// Returns (value targets) after [`RolloutBuffer::finish`].
    pub fn returns(&self) -> &[f32] {
        &self.ret
    }

    /// Stored observations, row-major `[len, obs_dim]`.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    pub fn is_full(&self) -> bool {
        self.len() >= self.capacity
    }

    pub fn clear(&mut self) {
        for v in [
            &mut self.obs,
            &mut self.act,
            &mut self.log_prob,
            &mut self.rew,
            &mut self.value,
            &mut self.next_value,
            &mut self.terminal,
            &mut self.episode_end,
            &mut self.adv,
            &mut self.ret,
        ] {
            v.clear();
        }
    }

    pub fn push(&mut self, s: RolloutStep<'_>) -> Result<()> {
        if self.is_full() {
            bail!("rollout buffer full ({} steps)", self.capacity);
        }
        if s.obs.len() != self.obs_dim || s.act.len() != self.act_dim {
            bail!("rollout step: obs {} / act {} values", s.obs.len(), s.act.len());
        }
        self.obs.extend_from_slice(s.obs);
        self.act.extend_from_slice(s.act);
        self.log_prob.push(s.log_prob);
        self.rew.push(s.rew);
        self.value.push(s.value);
        self.next_value.push(s.next_value);
        self.terminal.push(s.terminal as u8 as f32);
        self.episode_end.push(s.episode_end as u8 as f32);
        Ok(())
    }

    /// GAE over the stored steps; the last step's recursion is cut (nothing follows it).
    /// Returns the raw advantages (normalise per minibatch or here, as the algorithm wants).
    pub fn finish(&mut self, gamma: f32, lambda: f32) -> &[f32] {
        let mut ends = self.episode_end.clone();
        if let Some(last) = ends.last_mut() {
            *last = 1.0;
        }
        let (adv, ret) =
            compute_gae_split(&self.rew, &self.value, &self.next_value, &self.terminal, &ends, gamma, lambda);
        self.adv = adv;
        self.ret = ret;
        &self.adv
    }

    /// Advantages ← (A − mean)/(std + 1e-8) over the whole rollout (unbiased std, as
    /// `torch.Tensor.std`). For per-minibatch normalisation do it on `RolloutBatch::adv`.
    pub fn normalize_advantages(&mut self) {
        let n = self.adv.len().max(1) as f32;
        let mean = self.adv.iter().sum::<f32>() / n;
        // Unbiased (n − 1), as torch's `A.std()`.
        let var = self.adv.iter().map(|a| (a - mean) * (a - mean)).sum::<f32>() / (n - 1.0).max(1.0);
        let std = var.sqrt();
        for a in &mut self.adv {
            *a = (*a - mean) / (std + 1e-8);
        }
    }

    /// Shuffled minibatches covering the rollout once (the last may be smaller).
    pub fn minibatches(&self, batch_size: usize, rng: &mut impl Rng, device: &Device) -> Result<Vec<RolloutBatch>> {
        if self.adv.len() != self.len() {
            bail!("call finish() before minibatches()");
        }
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.shuffle(rng);
        idx.chunks(batch_size).map(|c| self.gather(c, device)).collect()
    }

    fn gather(&self, idx: &[usize], device: &Device) -> Result<RolloutBatch> {
        let (od, ad, b) = (self.obs_dim, self.act_dim, idx.len());
        let rows = |src: &[f32], d: usize| -> Vec<f32> {
            idx.iter().flat_map(|&i| src[i * d..(i + 1) * d].iter().copied()).collect()
        };
        Ok(RolloutBatch {
            obs: Tensor::from_vec(rows(&self.obs, od), (b, od), device)?,
            act: Tensor::from_vec(rows(&self.act, ad), (b, ad), device)?,
            log_prob: Tensor::from_vec(rows(&self.log_prob, 1), (b, 1), device)?,
            adv: Tensor::from_vec(rows(&self.adv, 1), (b, 1), device)?,
            ret: Tensor::from_vec(rows(&self.ret, 1), (b, 1), device)?,
        })
    }
}
