//! LayerNorm over the last dimension, composed from primitive tensor ops.
//!
//! candle-nn 0.11's fused `LayerNorm` records no backward for contiguous inputs
//! (candle issues #2977, #3011, #3569, #3752): everything upstream
//! would silently get no gradient. This one is built from mean, sub, sqr, add,
//! sqrt, div and the affine, all of which backpropagate.
//!
//! Shapes: `x [B, H] → [B, H]`; `gamma`, `beta`: `[H]`, initialised 1 and 0
//! (PyTorch's `nn.LayerNorm` defaults, eps 1e-5).

use candle_core::{DType, Device, Result, Tensor, Var, D};

use super::linear::Grad;

pub struct LayerNorm {
    pub gamma: Var,
    pub beta: Var,
    pub eps: f64,
}

impl LayerNorm {
    pub fn new(dim: usize, device: &Device) -> Result<Self> {
        Ok(Self { gamma: Var::ones(dim, DType::F32, device)?, beta: Var::zeros(dim, DType::F32, device)?, eps: 1e-5 })
    }

    /// (gamma, beta), detached when `Frozen`.
    pub fn params(&self, grad: Grad) -> (Tensor, Tensor) {
        match grad {
            Grad::Track => (self.gamma.as_tensor().clone(), self.beta.as_tensor().clone()),
            Grad::Frozen => (self.gamma.as_detached_tensor(), self.beta.as_detached_tensor()),
        }
    }

    /// The composed LayerNorm (no ReLU); the networks run the fused
    /// `nets::fused::layer_norm_relu`, tested against this.
    pub fn forward(&self, x: &Tensor, grad: Grad) -> Result<Tensor> {
        let (g, b) = self.params(grad);
        let mean = x.mean_keepdim(D::Minus1)?;
        let xc = x.broadcast_sub(&mean)?;
        let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
        let xn = xc.broadcast_div(&(var + self.eps)?.sqrt()?)?;
        xn.broadcast_mul(&g)?.broadcast_add(&b)
    }

    pub fn vars(&self) -> Vec<Var> {
        vec![self.gamma.clone(), self.beta.clone()]
    }
}
