//! Critic ensemble Q_1..Q_N(s, a) and the PPO value net V(s).
//!
//! Member i (the CS224R HW2 starter code's critic): concat(obs, act) → 256 →
//! LayerNorm → ReLU → 256 → LayerNorm → ReLU → 1. The ensemble is N separate
//! MLPs: at hidden 256 a batched `[N, in, out]` net was measured no faster
//! (candle 0.11.1, 2 cores), and separate members let the learner split them
//! over two threads.
//!
//! Shapes: `obs [B, obs_dim]`, `act [B, act_dim]` → `[N, B, 1]`
//! (or `[k, B, 1]` for a subset of members).

use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;

use super::linear::Grad;
use super::mlp::{Mlp, MlpConfig};
use super::Params;

#[derive(Clone, Debug)]
pub struct CriticConfig {
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Width of both hidden layers.
    pub hidden: usize,
    /// Ensemble size N.
    pub num_critics: usize,
}

pub struct CriticEnsemble {
    cfg: CriticConfig,
    members: Vec<Mlp>,
}

fn body(in_dim: usize, hidden: usize) -> MlpConfig {
    MlpConfig { in_dim, hidden: vec![hidden, hidden], out_dim: 1, layer_norm: true }
}

impl CriticEnsemble {
    pub fn new(cfg: &CriticConfig, device: &Device, rng: &mut impl Rng) -> Result<Self> {
        let mc = body(cfg.obs_dim + cfg.act_dim, cfg.hidden);
        let members = (0..cfg.num_critics).map(|_| Mlp::new(&mc, device, rng)).collect::<Result<_>>()?;
        Ok(Self { cfg: cfg.clone(), members })
    }

    pub fn config(&self) -> &CriticConfig {
        &self.cfg
    }

    pub fn len(&self) -> usize {
        self.members.len()
    }

    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The member input `concat(obs, act)` → `[B, obs_dim + act_dim]`.
    pub fn input(obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        Tensor::cat(&[obs, act], 1)
    }

    /// All members, tracked: `[N, B, 1]`.
    pub fn forward(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        let all: Vec<usize> = (0..self.len()).collect();
        self.forward_members(obs, act, &all, Grad::Track)
    }

    /// The members in `idx`, in that order: `[idx.len(), B, 1]`.
    /// `Grad::Frozen` for targets and inside the actor loss.
    pub fn forward_members(&self, obs: &Tensor, act: &Tensor, idx: &[usize], grad: Grad) -> Result<Tensor> {
        let x = Self::input(obs, act)?;
        let qs = idx.iter().map(|&i| self.members[i].forward(&x, grad)).collect::<Result<Vec<_>>>()?;
        Tensor::stack(&qs, 0)
    }

    /// Member i on a prepared input `x = input(obs, act)`: `[B, 1]`.
    pub fn forward_member(&self, i: usize, x: &Tensor, grad: Grad) -> Result<Tensor> {
        self.members[i].forward(x, grad)
    }

    /// Two distinct members drawn uniformly, for the target min.
    pub fn random_pair(&self, rng: &mut impl Rng) -> [usize; 2] {
        let n = self.len();
        assert!(n >= 2, "the target min needs at least two critics");
        let i = rng.gen_range(0..n);
        let j = (i + rng.gen_range(1..n)) % n;
        [i, j]
    }

    /// min(Q_i, Q_j)(obs, act) over two distinct random members, parameters frozen
    /// (the TD target's critic term): `[B, 1]`, and the pair drawn. With
    /// `parallel` the two members run on two threads (same result).
    pub fn min_of_random_pair(
        &self,
        obs: &Tensor,
        act: &Tensor,
        rng: &mut impl Rng,
        parallel: bool,
    ) -> Result<(Tensor, [usize; 2])> {
        let [i, j] = self.random_pair(rng);
        let x = Self::input(obs, act)?;
        let q = |m: usize| self.members[m].forward(&x, Grad::Frozen);
        let (qi, qj) = if parallel { super::join(|| q(i), || q(j)) } else { (q(i), q(j)) };
        Ok((qi?.minimum(&qj?)?, [i, j]))
    }

    /// Member i's network.
    pub fn member(&self, i: usize) -> &Mlp {
        &self.members[i]
    }

    /// Member i's parameters (for per-member optimisers or thread splits).
    pub fn member_vars(&self, i: usize) -> Vec<Var> {
        self.members[i].vars()
    }

    pub fn deep_clone(&self) -> Result<Self> {
        let members = self.members.iter().map(Mlp::deep_clone).collect::<Result<_>>()?;
        Ok(Self { cfg: self.cfg.clone(), members })
    }
}

impl Params for CriticEnsemble {
    fn named_vars(&self) -> Vec<(String, Var)> {
        self.members.iter().enumerate().flat_map(|(i, m)| m.named_vars(&format!("q{i}."))).collect()
    }
}

/// PPO value net V(s): the critic body on obs only. `obs [B, obs_dim] → [B, 1]`.
pub struct ValueNet {
    mlp: Mlp,
}

impl ValueNet {
    pub fn new(obs_dim: usize, hidden: usize, device: &Device, rng: &mut impl Rng) -> Result<Self> {
        Ok(Self { mlp: Mlp::new(&body(obs_dim, hidden), device, rng)? })
    }

    pub fn forward(&self, obs: &Tensor, grad: Grad) -> Result<Tensor> {
        self.mlp.forward(obs, grad)
    }
}

impl Params for ValueNet {
    fn named_vars(&self) -> Vec<(String, Var)> {
        self.mlp.named_vars("")
    }
}
