//! TruncatedNormal with DrQ-v2 semantics (DrQ-v2 `utils.TruncatedNormal`).
//!
//! A Normal(μ, σ) whose *samples* are squashed into the action box:
//! `sample(clip)`: ε = σ·N(0,1), clamped to ±clip if given; x = μ + ε, clamped
//! to [−1+1e-6, 1−1e-6] with a straight-through gradient (forward clamped,
//! backward identity: `x + (clamp(x) − x).detach()`). `log_prob`, `entropy`
//! and `mean` are those of the *untruncated* Normal, per dimension.
//!
//! Shapes: `mean [B, A]`; σ a scalar or `[B, A]`; every method returns `[B, A]`.

use candle_core::{Device, Result, Tensor};
use rand::Rng;
use rand_distr::StandardNormal;

const LOW: f64 = -1.0 + 1e-6;
const HIGH: f64 = 1.0 - 1e-6;
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// Standard deviation of a [`TruncatedNormal`].
#[derive(Clone, Debug)]
pub enum Std {
    /// One fixed σ for every dimension (the off-policy actor's schedule value).
    Fixed(f64),
    /// A σ per element, broadcastable to the mean (a learned head).
    Tensor(Tensor),
}

#[derive(Clone, Debug)]
pub struct TruncatedNormal {
    mean: Tensor,
    std: Std,
}

/// `[shape]` of N(0, 1) draws from a seeded RNG (candle's own `randn` uses the
/// thread RNG and would break reproducibility).
pub fn standard_normal(shape: &[usize], device: &Device, rng: &mut impl Rng) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| rng.sample(StandardNormal)).collect();
    Tensor::from_vec(v, shape, device)
}

impl TruncatedNormal {
    pub fn new(mean: Tensor, std: Std) -> Self {
        Self { mean, std }
    }

    /// μ of the untruncated Normal (the eval action).
    pub fn mean(&self) -> &Tensor {
        &self.mean
    }

    pub fn std(&self) -> &Std {
        &self.std
    }

    /// A reparameterised sample in [−1+1e-6, 1−1e-6] (straight-through clamp).
    pub fn sample(&self, clip: Option<f64>, rng: &mut impl Rng) -> Result<Tensor> {
        let eps = standard_normal(self.mean.dims(), self.mean.device(), rng)?;
        let eps = match &self.std {
            Std::Fixed(s) => (eps * *s)?,
            Std::Tensor(s) => eps.broadcast_mul(s)?,
        };
        let eps = match clip {
            Some(c) => eps.clamp(-c, c)?,
            None => eps,
        };
        let x = (&self.mean + eps)?;
        straight_through_clamp(&x, LOW, HIGH)
    }

    /// log N(value; μ, σ) per dimension (untruncated).
    pub fn log_prob(&self, value: &Tensor) -> Result<Tensor> {
        let d = value.broadcast_sub(&self.mean)?.sqr()?;
        match &self.std {
            Std::Fixed(s) => d.affine(-0.5 / (s * s), -(s.ln() + HALF_LN_2PI)),
            Std::Tensor(s) => {
                let var2 = (s.sqr()? * 2.0)?;
                let quad = d.broadcast_div(&var2)?;
                (quad.neg()?.broadcast_sub(&s.log()?))? - HALF_LN_2PI
            }
        }
    }

    /// Entropy ½ + ½ln(2π) + ln σ per dimension (untruncated), shaped like the mean.
    pub fn entropy(&self) -> Result<Tensor> {
        match &self.std {
            Std::Fixed(s) => self.mean.ones_like()? * (0.5 + HALF_LN_2PI + s.ln()),
            Std::Tensor(s) => {
                let h = (s.log()? + (0.5 + HALF_LN_2PI))?;
                h.broadcast_as(self.mean.shape())?.contiguous()
            }
        }
    }
}

/// KL(p ‖ q) of the untruncated Normals per dimension, `[B, A]`:
/// ln(σ_q/σ_p) + (σ_p² + (μ_p − μ_q)²) / (2σ_q²) − ½. Gradients flow into
/// `p` (and `q` unless it was built frozen). Computed from the parameters, it
/// stays finite wherever σ_q is above f32's range limits, whatever the actions.
pub fn kl_normal(p: &TruncatedNormal, q: &TruncatedNormal) -> Result<Tensor> {
    let shape = p.mean.shape().clone();
    let sd = |d: &TruncatedNormal| -> Result<Tensor> {
        match &d.std {
            Std::Fixed(s) => p.mean.ones_like()? * *s,
            Std::Tensor(s) => s.broadcast_as(&shape)?.contiguous(),
        }
    };
    let (sp, sq) = (sd(p)?, sd(q)?);
    let log_ratio = (sq.log()? - sp.log()?)?;
    let num = (sp.sqr()? + (&p.mean - &q.mean)?.sqr()?)?;
    let quad = (num / (sq.sqr()? * 2.0)?)?;
    (log_ratio + quad)? - 0.5
}

/// Forward: `clamp(x, lo, hi)`; backward: identity (gradient 1 everywhere).
///
/// Written `clamp(x).detach() + (x − x.detach())` rather than DrQ-v2's
/// `x + (clamp(x) − x).detach()`: the same gradient, but the forward value is
/// the clamped one bit for bit (`x − x` is exactly 0, while `x + (c − x)` can
/// round past the bound by an ulp of x).
pub fn straight_through_clamp(x: &Tensor, lo: f64, hi: f64) -> Result<Tensor> {
    let clamped = x.clamp(lo, hi)?.detach();
    clamped + (x - x.detach())?
}
