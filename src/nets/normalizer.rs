//! Running mean/std normalisation of observations and goals (OpenAI
//! baselines' HER normaliser): sums and squared sums over everything seen,
//! std = √max(eps², E[x²] − E[x]²), and (x − mean)/std clipped to ±clip.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    pub dim: usize,
    pub eps: f64,
    pub clip: f64,
    pub sum: Vec<f64>,
    pub sumsq: Vec<f64>,
    pub count: f64,
    /// Recomputed by [`Normalizer::recompute`]; what [`Normalizer::normalize`] uses.
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Normalizer {
    pub fn new(dim: usize, eps: f64, clip: f64) -> Self {
        Normalizer {
            dim,
            eps,
            clip,
            sum: vec![0.0; dim],
            sumsq: vec![0.0; dim],
            count: 0.0,
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
        }
    }

    /// Adds the rows of `x` (`n × dim`, row-major) to the sums.
    pub fn update(&mut self, x: &[f32]) {
        assert_eq!(x.len() % self.dim, 0, "normaliser input is not a multiple of {}", self.dim);
        for row in x.chunks_exact(self.dim) {
            for (i, &v) in row.iter().enumerate() {
                let v = f64::from(v);
                self.sum[i] += v;
                self.sumsq[i] += v * v;
            }
            self.count += 1.0;
        }
    }

    /// mean and std from the sums (baselines recomputes after each update).
    pub fn recompute(&mut self) {
        if self.count == 0.0 {
            return;
        }
        for i in 0..self.dim {
            let m = self.sum[i] / self.count;
            self.mean[i] = m;
            self.std[i] = (self.sumsq[i] / self.count - m * m).max(self.eps * self.eps).sqrt();
        }
    }

    /// Normalises `x` in place (`n × dim`).
    pub fn normalize(&self, x: &mut [f32]) {
        for row in x.chunks_exact_mut(self.dim) {
            for (i, v) in row.iter_mut().enumerate() {
                *v = ((f64::from(*v) - self.mean[i]) / self.std[i]).clamp(-self.clip, self.clip) as f32;
            }
        }
    }
}
