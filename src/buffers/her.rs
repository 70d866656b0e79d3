//! Hindsight experience replay: whole episodes stored, goals relabelled when a
//! minibatch is sampled (Andrychowicz et al. 2017; OpenAI baselines' sampler).
//!
//! An episode of `T` steps keeps `T + 1` observations and achieved goals, `T`
//! desired goals and actions. A sample picks an episode and a step `t`
//! uniformly; then, with probability `future_p = 1 − 1/(1 + k)` (`future`), the
//! goal is replaced by the achieved goal of a step `t' ∈ [t + 1, T]` of the same
//! episode (uniform); `final` uses step `T`'s; `episode` any step `t' ∈ [0, T]`;
//! `none` never relabels. The reward is recomputed from the goal actually used
//! and the achieved goal after the transition (`ag[t + 1]`).

use crate::envs::fetch::GOAL_DIM;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Which achieved goals replace the desired one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HerStrategy {
    /// A later step of the same episode.
    Future,
    /// The episode's last achieved goal.
    Final,
    /// Any step of the same episode.
    Episode,
    /// No relabelling: plain DDPG on the env's goals.
    None,
}

/// `her:` of the HER configs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HerConfig {
    pub strategy: HerStrategy,
    /// Relabelled : original = k : 1 (`future_p = 1 − 1/(1 + k)`).
    pub k: usize,
}

impl HerConfig {
    /// The probability that a sampled transition's goal is relabelled.
    pub fn relabel_p(&self) -> f64 {
        match self.strategy {
            HerStrategy::None => 0.0,
            _ => 1.0 - 1.0 / (1.0 + self.k as f64),
        }
    }
}

/// One episode as collected.
#[derive(Debug, Clone, Default)]
pub struct Episode {
    /// `(T + 1) × obs_dim`
    pub obs: Vec<f32>,
    /// `(T + 1) × 3`
    pub ag: Vec<f32>,
    /// `T × 3`
    pub g: Vec<f32>,
    /// `T × act_dim`
    pub u: Vec<f32>,
}

/// A sampled minibatch, row-major `n × dim` each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HerBatch {
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub goal: Vec<f32>,
    pub act: Vec<f32>,
    pub reward: Vec<f32>,
    /// Per row: the step t, and the step whose achieved goal became the goal (None: not relabelled).
    pub t: Vec<usize>,
    pub source: Vec<Option<usize>>,
    pub episode: Vec<usize>,
}

/// A ring of whole episodes of a fixed length `T`.
pub struct HerBuffer {
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Steps per episode.
    pub horizon: usize,
    capacity: usize,
    obs: Vec<f32>,
    ag: Vec<f32>,
    g: Vec<f32>,
    u: Vec<f32>,
    len: usize,
    next: usize,
}

impl HerBuffer {
    /// Room for `capacity_transitions / horizon` episodes (at least one).
    pub fn new(obs_dim: usize, act_dim: usize, horizon: usize, capacity_transitions: usize) -> Self {
        let capacity = (capacity_transitions / horizon).max(1);
        HerBuffer {
            obs_dim,
            act_dim,
            horizon,
            capacity,
            obs: Vec::new(),
            ag: Vec::new(),
            g: Vec::new(),
            u: Vec::new(),
            len: 0,
            next: 0,
        }
    }

    /// Stored episodes.
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Stored transitions.
    pub fn transitions(&self) -> usize {
        self.len * self.horizon
    }
    pub fn capacity_episodes(&self) -> usize {
        self.capacity
    }

    /// Stores an episode, overwriting the oldest when full. Panics on a wrong length.
    pub fn store(&mut self, ep: &Episode) {
        let (t, od, ad) = (self.horizon, self.obs_dim, self.act_dim);
        assert_eq!(ep.obs.len(), (t + 1) * od, "episode observations");
        assert_eq!(ep.ag.len(), (t + 1) * GOAL_DIM, "episode achieved goals");
        assert_eq!(ep.g.len(), t * GOAL_DIM, "episode goals");
        assert_eq!(ep.u.len(), t * ad, "episode actions");
        if self.len < self.capacity {
            self.obs.extend_from_slice(&ep.obs);
            self.ag.extend_from_slice(&ep.ag);
            self.g.extend_from_slice(&ep.g);
            self.u.extend_from_slice(&ep.u);
            self.len += 1;
        } else {
            let i = self.next;
            self.obs[i * (t + 1) * od..(i + 1) * (t + 1) * od].copy_from_slice(&ep.obs);
            self.ag[i * (t + 1) * GOAL_DIM..(i + 1) * (t + 1) * GOAL_DIM].copy_from_slice(&ep.ag);
            self.g[i * t * GOAL_DIM..(i + 1) * t * GOAL_DIM].copy_from_slice(&ep.g);
            self.u[i * t * ad..(i + 1) * t * ad].copy_from_slice(&ep.u);
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// The index of the most recently stored episode.
    pub fn newest(&self) -> Option<usize> {
        (self.len > 0).then(|| (self.next + self.capacity - 1) % self.capacity)
    }

    fn ag_at(&self, ep: usize, t: usize) -> &[f32] {
        let o = (ep * (self.horizon + 1) + t) * GOAL_DIM;
        &self.ag[o..o + GOAL_DIM]
    }

    /// `n` transitions from the episodes `from` (all stored ones when None),
    /// relabelled per `her`, rewards from `reward(achieved_next, goal)`.
    pub fn sample(
        &self,
        n: usize,
        her: &HerConfig,
        from: Option<usize>,
        rng: &mut impl Rng,
        reward: impl Fn(&[f32], &[f32]) -> f32,
    ) -> HerBatch {
        assert!(self.len > 0, "sampling an empty HER buffer");
        let (t_max, od, ad) = (self.horizon, self.obs_dim, self.act_dim);
        let p = her.relabel_p();
        let mut b = HerBatch {
            obs: Vec::with_capacity(n * od),
            next_obs: Vec::with_capacity(n * od),
            goal: Vec::with_capacity(n * GOAL_DIM),
            act: Vec::with_capacity(n * ad),
            reward: Vec::with_capacity(n),
            t: Vec::with_capacity(n),
            source: Vec::with_capacity(n),
            episode: Vec::with_capacity(n),
        };
        for _ in 0..n {
            let ep = from.unwrap_or_else(|| rng.gen_range(0..self.len));
            let t = rng.gen_range(0..t_max);
            let relabel = p > 0.0 && rng.gen::<f64>() < p;
            let source = relabel.then(|| match her.strategy {
                // baselines: t + 1 + floor(U·(T − t)), in [t + 1, T]
                HerStrategy::Future => t + 1 + ((rng.gen::<f64>() * (t_max - t) as f64) as usize).min(t_max - t - 1),
                HerStrategy::Final => t_max,
                HerStrategy::Episode => rng.gen_range(0..=t_max),
                HerStrategy::None => unreachable!(),
            });
            let o = (ep * (t_max + 1) + t) * od;
            b.obs.extend_from_slice(&self.obs[o..o + od]);
            b.next_obs.extend_from_slice(&self.obs[o + od..o + 2 * od]);
            let goal: &[f32] = match source {
                Some(s) => self.ag_at(ep, s),
                None => &self.g[(ep * t_max + t) * GOAL_DIM..(ep * t_max + t + 1) * GOAL_DIM],
            };
            b.goal.extend_from_slice(goal);
            b.reward.push(reward(self.ag_at(ep, t + 1), goal));
            b.act.extend_from_slice(&self.u[(ep * t_max + t) * ad..(ep * t_max + t + 1) * ad]);
            b.t.push(t);
            b.source.push(source);
            b.episode.push(ep);
        }
        b
    }

    /// The stored arrays (obs, ag, g, u), the count and the ring position: a snapshot.
    pub fn parts(&self) -> (&[f32], &[f32], &[f32], &[f32], usize, usize) {
        (&self.obs, &self.ag, &self.g, &self.u, self.len, self.next)
    }

    /// Restores what [`HerBuffer::parts`] gave (same dims and capacity).
    pub fn set_parts(
        &mut self,
        obs: Vec<f32>,
        ag: Vec<f32>,
        g: Vec<f32>,
        u: Vec<f32>,
        len: usize,
        next: usize,
    ) -> anyhow::Result<()> {
        let t = self.horizon;
        let ok = len <= self.capacity
            && next < self.capacity
            && obs.len() == len * (t + 1) * self.obs_dim
            && ag.len() == len * (t + 1) * GOAL_DIM
            && g.len() == len * t * GOAL_DIM
            && u.len() == len * t * self.act_dim;
        if !ok {
            anyhow::bail!("HER buffer snapshot does not fit this buffer ({len} episodes, capacity {})", self.capacity);
        }
        (self.obs, self.ag, self.g, self.u, self.len, self.next) = (obs, ag, g, u, len, next);
        Ok(())
    }
}
