//! Target networks: θ̄ ← (1 − τ)·θ̄ + τ·θ, in place, matched by position
//! (both sides come from the same `Params::vars()` order), never by name.

use candle_core::{bail, CpuStorage, InplaceOp1, Layout, Result, Var};

use super::with_f32;

struct Lerp<'a> {
    src: &'a [f32],
    tau: f32,
}

impl InplaceOp1 for Lerp<'_> {
    fn name(&self) -> &'static str {
        "ema-lerp"
    }

    fn cpu_fwd(&self, storage: &mut CpuStorage, layout: &Layout) -> Result<()> {
        let dst = super::f32_mut(storage, layout, "target")?;
        if dst.len() != self.src.len() {
            bail!("ema: {} target vs {} online elements", dst.len(), self.src.len());
        }
        let (keep, tau) = (1.0 - self.tau, self.tau);
        for (d, s) in dst.iter_mut().zip(self.src) {
            *d = keep * *d + tau * *s;
        }
        Ok(())
    }
}

/// θ̄ ← (1 − τ)·θ̄ + τ·θ for each pair (`online[i]`, `target[i]`).
pub fn soft_update(online: &[Var], target: &[Var], tau: f64) -> Result<()> {
    if online.len() != target.len() {
        bail!("ema: {} online vs {} target parameters", online.len(), target.len());
    }
    for (o, t) in online.iter().zip(target) {
        if o.id() == t.id() {
            bail!("ema: a parameter is its own target");
        }
        with_f32(o.as_tensor(), |src| t.as_tensor().inplace_op1(&Lerp { src, tau: tau as f32 }))??;
    }
    Ok(())
}

/// θ̄ ← θ (τ = 1).
pub fn hard_update(online: &[Var], target: &[Var]) -> Result<()> {
    soft_update(online, target, 1.0)
}
