//! Actor: obs → MLP (ReLU) → tanh mean, with a fixed or a learned σ.
//!
//! * Off-policy AC (CS224R HW2 2026 Problem 3): `hidden 256 × 2`, `StdMode::Fixed`; σ comes from
//!   the caller's schedule on every call (`dist(obs, Some(0.1))`).
//! * PPO (CS224R HW2 2026 Problem 2): `hidden 64 × 2`, `StdMode::Learned`; the last Linear has
//!   `2·act_dim` outputs, the first half the mean head (tanh), the second the
//!   log-σ head, σ = exp(head).clamp(1e-5, 1) (`dist(obs, None)`), or, with
//!   [`StdBounds::soft`], σ = exp(ln lo + (ln hi − ln lo)·sigmoid(head)): the
//!   same range without the clamp's dead zones.
//!
//! Shapes: `obs [B, obs_dim]` → distribution over `[B, act_dim]`.

use candle_core::{bail, Device, Result, Tensor, Var, D};
use rand::Rng;

use super::dist::{Std, TruncatedNormal};
use super::linear::Grad;
use super::mlp::{Mlp, MlpConfig};
use super::Params;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StdMode {
    /// σ passed in per call (a schedule).
    Fixed,
    /// σ from a learned head, within `StdBounds`.
    Learned(StdBounds),
}

/// How a learned σ head is kept in `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StdBounds {
    pub min: f64,
    pub max: f64,
    /// `false`: σ = exp(head).clamp(min, max) (the course; no gradient outside
    /// the range, so a head that leaves it never comes back); `true`:
    /// σ = exp(ln min + (ln max − ln min)·sigmoid(head)), smooth, with a
    /// gradient for |head| up to ≈ 17 (where tanh rounds to ±1 in f32). A head
    /// of 0 gives σ = √(min·max), where the clamp gives 1.
    pub soft: bool,
    /// With the clamp (`soft: false`): `true` passes the gradient through its
    /// upper bound (log σ = min(head, ln max) forward, identity backward
    /// there), so a head that starts above `max` is pulled back when the loss
    /// asks for a smaller σ; below `min` it stays the course's flat clamp (a
    /// pass-through there lets the head drift down without end, measured to
    /// wreck BC). `false` is the course's clamp. Same σ forward either way.
    pub straight_through: bool,
}

impl StdBounds {
    /// Bounds `[min, max]` as `agent.min_std` / `agent.max_std` give them,
    /// checked: 0 < min < max, both normal, finite f32 values.
    pub fn checked(min: f64, max: f64, soft: bool) -> anyhow::Result<Self> {
        // σ is computed in f32: both bounds must be normal, finite f32 values
        // (a min_std of 1e-50 would round to 0 and log σ to −inf).
        let f32_ok = |v: f64| v >= f32::MIN_POSITIVE as f64 && v <= f32::MAX as f64;
        if !(min < max && f32_ok(min) && f32_ok(max)) {
            // Plain notation unless that would be a wall of zeros.
            let show =
                |v: f64| if v != 0.0 && !(1e-6..1e9).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") };
            anyhow::bail!(
                "agent.min_std={} and agent.max_std={}: need 0 < min_std < max_std, both finite and within f32 range ({:e} … {:e})",
                show(min),
                show(max),
                f32::MIN_POSITIVE,
                f32::MAX
            );
        }
        Ok(StdBounds { min, max, soft, straight_through: false })
    }

    /// The same bounds with the clamp's gradient passed through (see [`StdBounds::straight_through`]).
    pub fn with_straight_through(self, on: bool) -> Self {
        StdBounds { straight_through: on, ..self }
    }

    /// The course's PPO actor: exp(head).clamp(1e-5, 1).
    pub const COURSE: StdBounds = StdBounds { min: 1e-5, max: 1.0, soft: false, straight_through: false };

    /// σ of a head tensor (any shape).
    pub fn apply(&self, head: &Tensor) -> Result<Tensor> {
        if self.soft {
            let (lo, hi) = (self.min.ln(), self.max.ln());
            // sigmoid(h) = (tanh(h/2) + 1)/2: no overflow for any h (exp(−h) would).
            let sig = (head * 0.5)?.tanh()?.affine(0.5, 0.5)?;
            sig.affine(hi - lo, lo)?.exp()
        } else if self.straight_through {
            let floored = head.clamp(self.min.ln(), f64::INFINITY)?;
            crate::nets::dist::straight_through_clamp(&floored, self.min.ln(), self.max.ln())?.exp()
        } else {
            // exp(head) overflows f32 above ~88.7: the clamp then gives 1 but its
            // backward 0 · ∞ = NaN. Capping the head first changes no σ (exp(80)
            // is far above any max) and no gradient below the cap.
            head.minimum(EXP_CAP)?.exp()?.clamp(self.min, self.max)
        }
    }
}

/// Heads above this are capped before exp (see [`StdBounds::apply`]).
const EXP_CAP: f64 = 80.0;

#[cfg(test)]
mod tests {
    use super::StdBounds;
    use candle_core::{Device, Var};

    /// A head far above the clamp (the NaN that stopped a PPO run at 886k
    /// frames): σ is the max and every gradient is finite (0 above the clamp).
    #[test]
    fn a_huge_head_gives_the_max_and_a_finite_gradient() {
        let b = StdBounds { min: 0.1, max: 1.0, soft: false, straight_through: false };
        let head = Var::new(&[100f32, 0.5, -200.0, -1.0], &Device::Cpu).unwrap();
        let sigma = b.apply(head.as_tensor()).unwrap();
        let got = sigma.to_vec1::<f32>().unwrap();
        assert_eq!(got[0], 1.0);
        assert_eq!(got[2], 0.1);
        assert_eq!(got[3], (-1f32).exp());
        let grads = sigma.sum_all().unwrap().backward().unwrap();
        let g = grads.get(head.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        assert!(g.iter().all(|v| v.is_finite()), "{g:?}");
        assert_eq!((g[0], g[2]), (0.0, 0.0));
        assert_eq!(g[3], (-1f32).exp());
    }
}

#[derive(Clone, Debug)]
pub struct ActorConfig {
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Width of each hidden layer.
    pub hidden: usize,
    /// Number of hidden layers (2 in both course actors).
    pub depth: usize,
    pub std: StdMode,
}

impl ActorConfig {
    /// The off-policy actor of the CS224R HW2 starter code: 39 → 256 → 256 → 4, fixed σ.
    pub fn off_policy(obs_dim: usize, act_dim: usize) -> Self {
        Self { obs_dim, act_dim, hidden: 256, depth: 2, std: StdMode::Fixed }
    }

    /// The PPO actor of the CS224R HW2 2026 starter code: 39 → 64 → 64 → (4 mean,
    /// 4 log-σ), σ bounded the course's way.
    pub fn ppo(obs_dim: usize, act_dim: usize) -> Self {
        Self { obs_dim, act_dim, hidden: 64, depth: 2, std: StdMode::Learned(StdBounds::COURSE) }
    }
}

pub struct Actor {
    cfg: ActorConfig,
    mlp: Mlp,
}

impl Actor {
    pub fn new(cfg: &ActorConfig, device: &Device, rng: &mut impl Rng) -> Result<Self> {
        let heads = match cfg.std {
            StdMode::Fixed => 1,
            StdMode::Learned(_) => 2,
        };
        let mlp = Mlp::new(
            &MlpConfig {
                in_dim: cfg.obs_dim,
                hidden: vec![cfg.hidden; cfg.depth],
                out_dim: heads * cfg.act_dim,
                layer_norm: false,
            },
            device,
            rng,
        )?;
        Ok(Self { cfg: cfg.clone(), mlp })
    }

    pub fn config(&self) -> &ActorConfig {
        &self.cfg
    }

    /// π(·|obs). `std` must be `Some(σ)` for a fixed-σ actor and `None` for a learned one.
    pub fn dist(&self, obs: &Tensor, std: Option<f64>) -> Result<TruncatedNormal> {
        self.dist_with(obs, std, Grad::Track)
    }

    /// As [`Actor::dist`], choosing whether the actor's own parameters are tracked
    /// (`Grad::Frozen` for target actions a′ ~ π(s′) and for acting).
    pub fn dist_with(&self, obs: &Tensor, std: Option<f64>, grad: Grad) -> Result<TruncatedNormal> {
        self.head(self.mlp.forward(obs, grad)?, std)
    }

    /// As [`Actor::dist_with`] with `Grad::Frozen`, the batch's first and second
    /// halves of rows through the network on the learner's two threads
    /// ([`super::join`]), then joined. The same values: a row's products and
    /// activations do not depend on the other rows (gemm sums each output over
    /// k in one order whatever the rows around it; tested bitwise).
    pub fn dist_frozen_split(&self, obs: &Tensor, std: Option<f64>) -> Result<TruncatedNormal> {
        let bsz = obs.dim(0)?;
        if bsz < 2 {
            return self.dist_with(obs, std, Grad::Frozen);
        }
        let half = bsz / 2;
        let (lo, hi) = (obs.narrow(0, 0, half)?, obs.narrow(0, half, bsz - half)?);
        let net = |x: &Tensor| self.mlp.forward(x, Grad::Frozen);
        let (a, b) = super::join(|| net(&lo), || net(&hi));
        self.head(Tensor::cat(&[a?, b?], 0)?, std)
    }

    /// π from the network's output: tanh of the mean head, σ fixed or from its head.
    fn head(&self, out: Tensor, std: Option<f64>) -> Result<TruncatedNormal> {
        match (self.cfg.std, std) {
            (StdMode::Fixed, Some(s)) => Ok(TruncatedNormal::new(out.tanh()?, Std::Fixed(s))),
            (StdMode::Learned(bounds), None) => {
                let a = self.cfg.act_dim;
                let mean = out.narrow(D::Minus1, 0, a)?.tanh()?;
                let std = bounds.apply(&out.narrow(D::Minus1, a, a)?)?;
                Ok(TruncatedNormal::new(mean, Std::Tensor(std)))
            }
            (StdMode::Fixed, None) => bail!("fixed-σ actor needs a σ"),
            (StdMode::Learned(_), Some(_)) => bail!("learned-σ actor takes no σ"),
        }
    }

    /// One action for one observation, no graph: the mean if `eval`, else a
    /// sample with no noise clip (DrQ-v2 `act`).
    pub fn act(&self, obs: &[f32], std: Option<f64>, eval: bool, rng: &mut impl Rng) -> Result<Vec<f32>> {
        let obs = Tensor::from_slice(obs, (1, obs.len()), &candle_core::Device::Cpu)?;
        let dist = self.dist_with(&obs, std, Grad::Frozen)?;
        let a = if eval { dist.mean().clone() } else { dist.sample(None, rng)? };
        a.squeeze(0)?.to_vec1()
    }

    pub fn deep_clone(&self) -> Result<Self> {
        Ok(Self { cfg: self.cfg.clone(), mlp: self.mlp.deep_clone()? })
    }
}

impl Params for Actor {
    fn named_vars(&self) -> Vec<(String, Var)> {
        self.mlp.named_vars("")
    }
}
