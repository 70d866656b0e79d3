//! Multi-layer perceptron: Linear → [LayerNorm] → ReLU, …, Linear.
//!
//! Shapes: `x [B, in_dim] → [B, out_dim]`. Every Linear is orthogonal-init with
//! zero bias (the CS224R HW2 starter code's init). With `layer_norm` each hidden
//! Linear is followed by a LayerNorm before the ReLU (the course critic);
//! without, plain ReLU (the actor).
//! `nets::tape` adds the hand-differentiated pass the off-policy learner uses.

use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;

use super::fused;
use super::layernorm::LayerNorm;
use super::linear::{Grad, Linear};

fn copy_var(v: &Var) -> Result<Var> {
    Var::from_tensor(&v.as_tensor().copy()?)
}

#[derive(Clone, Debug)]
pub struct MlpConfig {
    pub in_dim: usize,
    /// Width of each hidden layer, e.g. `[256, 256]`.
    pub hidden: Vec<usize>,
    pub out_dim: usize,
    /// LayerNorm after every hidden Linear (before the ReLU).
    pub layer_norm: bool,
}

pub struct Mlp {
    pub(super) layers: Vec<Linear>,
    pub(super) norms: Vec<LayerNorm>,
}

impl Mlp {
    pub fn new(cfg: &MlpConfig, device: &Device, rng: &mut impl Rng) -> Result<Self> {
        let mut dims = vec![cfg.in_dim];
        dims.extend(&cfg.hidden);
        dims.push(cfg.out_dim);
        let layers = dims.windows(2).map(|w| Linear::new(w[0], w[1], device, rng)).collect::<Result<Vec<_>>>()?;
        let norms = if cfg.layer_norm {
            cfg.hidden.iter().map(|&h| LayerNorm::new(h, device)).collect::<Result<_>>()?
        } else {
            Vec::new()
        };
        Ok(Self { layers, norms })
    }

    /// The forward pass through the fused kernels (`nets::fused`), one graph node
    /// per Linear(+ReLU) and per LayerNorm+ReLU.
    pub fn forward(&self, x: &Tensor, grad: Grad) -> Result<Tensor> {
        let last = self.layers.len() - 1;
        let track = grad == Grad::Track;
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            let (w, b) = layer.params(grad);
            match self.norms.get(i) {
                Some(norm) if i < last => {
                    h = fused::linear(&h, &w, &b, false, track)?;
                    let (g, beta) = norm.params(grad);
                    h = fused::layer_norm_relu(&h, &g, &beta, norm.eps, track)?;
                }
                _ => h = fused::linear(&h, &w, &b, i < last, track)?,
            }
        }
        Ok(h)
    }

    /// The same function from candle's primitive ops only (matmul, broadcast
    /// add, the composed LayerNorm, relu): the reference the fused path is tested
    /// against.
    pub fn forward_reference(&self, x: &Tensor, grad: Grad) -> Result<Tensor> {
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(&h, grad)?;
            if i < last {
                if let Some(norm) = self.norms.get(i) {
                    h = norm.forward(&h, grad)?;
                }
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    /// All parameters in a fixed order (layer by layer: weight, bias, then gamma, beta).
    pub fn vars(&self) -> Vec<Var> {
        self.named_vars("").into_iter().map(|(_, v)| v).collect()
    }

    /// Parameters with stable names for checkpoints (`{prefix}l0.weight`, `{prefix}ln0.gamma`, …).
    pub fn named_vars(&self, prefix: &str) -> Vec<(String, Var)> {
        let mut out = Vec::new();
        for (i, l) in self.layers.iter().enumerate() {
            out.push((format!("{prefix}l{i}.weight"), l.weight.clone()));
            out.push((format!("{prefix}l{i}.bias"), l.bias.clone()));
            if let Some(n) = self.norms.get(i) {
                out.push((format!("{prefix}ln{i}.gamma"), n.gamma.clone()));
                out.push((format!("{prefix}ln{i}.beta"), n.beta.clone()));
            }
        }
        out
    }

    /// A copy with its own storage (a target network).
    pub fn deep_clone(&self) -> Result<Self> {
        let layers = self
            .layers
            .iter()
            .map(|l| Ok(Linear { weight: copy_var(&l.weight)?, bias: copy_var(&l.bias)? }))
            .collect::<Result<_>>()?;
        let norms = self
            .norms
            .iter()
            .map(|n| Ok(LayerNorm { gamma: copy_var(&n.gamma)?, beta: copy_var(&n.beta)?, eps: n.eps }))
            .collect::<Result<_>>()?;
        Ok(Self { layers, norms })
    }

    /// The Linear layers, input first (tests check their init).
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }
}
