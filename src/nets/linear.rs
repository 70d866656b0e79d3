//! Fully connected layer with a seeded orthogonal init and zero bias.
//!
//! Shapes: `x [B, in] → y [B, out]`. The weight is stored as `[in, out]`
//! (so the forward pass is a plain `x · W`, no transpose), the bias as `[out]`.

use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;
use rand_distr::StandardNormal;

/// Whether a forward pass records a graph back to the parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grad {
    /// Parameters are tracked: `backward()` yields their gradients.
    Track,
    /// Parameters are used detached (target networks, the critic inside the
    /// actor loss): gradients still flow to the *inputs*, never to the weights.
    Frozen,
}

/// Orthogonal matrix of shape `[rows, cols]` (row-major), scaled by `gain`, drawn
/// from `rng` as in `torch.nn.init.orthogonal_`: a Gaussian matrix, QR (here
/// modified Gram–Schmidt on the tall orientation), signs fixed so diag(R) > 0.
/// If `rows ≥ cols` the columns are orthonormal, otherwise the rows are.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut impl Rng) -> Vec<f32> {
    let (m, n) = if rows >= cols { (rows, cols) } else { (cols, rows) };
    // q holds n column vectors of length m (column-major, in f64 for accuracy).
    let mut q: Vec<f64> = (0..m * n).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
    for j in 0..n {
        for i in 0..j {
            let (qi, qj) = (i * m, j * m);
            let dot: f64 = (0..m).map(|k| q[qi + k] * q[qj + k]).sum();
            for k in 0..m {
                q[qj + k] -= dot * q[qi + k];
            }
        }
        let qj = j * m;
        let norm = (0..m).map(|k| q[qj + k] * q[qj + k]).sum::<f64>().sqrt();
        for k in 0..m {
            q[qj + k] /= norm;
        }
    }
    let mut out = vec![0f32; rows * cols];
    for j in 0..n {
        for k in 0..m {
            let v = (gain * q[j * m + k]) as f32;
            if rows >= cols {
                out[k * cols + j] = v; // column j of a tall matrix
            } else {
                out[j * cols + k] = v; // row j of a wide matrix
            }
        }
    }
    out
}

/// `y = x · W + b` with `W [in, out]` orthogonal (gain 1) and `b = 0`.
pub struct Linear {
    pub weight: Var,
    pub bias: Var,
}

impl Linear {
    /// Orthogonal init of the PyTorch weight `[out, in]`, stored transposed.
    pub fn new(in_dim: usize, out_dim: usize, device: &Device, rng: &mut impl Rng) -> Result<Self> {
        let w = orthogonal(out_dim, in_dim, 1.0, rng); // [out, in] row-major
        let w = Tensor::from_vec(w, (out_dim, in_dim), device)?.t()?.contiguous()?;
        Ok(Self { weight: Var::from_tensor(&w)?, bias: Var::zeros(out_dim, DType::F32, device)? })
    }

    /// (weight, bias), detached when `Frozen`.
    pub fn params(&self, grad: Grad) -> (Tensor, Tensor) {
        match grad {
            Grad::Track => (self.weight.as_tensor().clone(), self.bias.as_tensor().clone()),
            Grad::Frozen => (self.weight.as_detached_tensor(), self.bias.as_detached_tensor()),
        }
    }

    /// `x · W + b` from primitive candle ops (the networks run `nets::fused::linear`).
    pub fn forward(&self, x: &Tensor, grad: Grad) -> Result<Tensor> {
        let (w, b) = self.params(grad);
        x.matmul(&w)?.broadcast_add(&b)
    }

    pub fn vars(&self) -> Vec<Var> {
        vec![self.weight.clone(), self.bias.clone()]
    }
}
