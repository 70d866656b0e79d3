//! The two losses of a deterministic actor-critic (DDPG; the `her` job's learner)
//! as named operations, each computed on the critic's hand-differentiated
//! [`Tape`], or without one on candle's graph ([`super::reference`], bitwise
//! the same gradients: the tests compare them). The critic is an [`Mlp`] on `[x, u]`.

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor};

use super::mlp::Mlp;
use super::tape::{Tape, Want};
use super::Adam;

/// Where the critic's gradients of one update are.
pub enum CriticGrads {
    /// candle's backward (the graph path).
    Graph(GradStore),
    /// The tape's `grads` (the taped path).
    Taped,
}

impl CriticGrads {
    /// One optimiser step with these gradients (`tape`: the one they are on).
    pub fn step(self, opt: &mut Adam, tape: Option<&Tape>) -> candle_core::Result<()> {
        match (self, tape) {
            (CriticGrads::Graph(g), _) => opt.step(&g),
            (CriticGrads::Taped, Some(tape)) => opt.step_slices(&tape.grads),
            (CriticGrads::Taped, None) => candle_core::bail!("ddpg: taped critic gradients without their tape"),
        }
    }
}

/// The critic's regression mean (Q(x, u) − y)²: (Q `[n, 1]`, the loss, its
/// gradients unless the loss is NaN/inf). `y` is a constant. Without a tape:
/// the reference on the graph.
pub fn q_regression(
    critic: &Mlp,
    x: &Tensor,
    u: &Tensor,
    y: &Tensor,
    tape: Option<&mut Tape>,
) -> Result<(Tensor, f32, Option<CriticGrads>)> {
    let n = x.dim(0)?;
    match tape {
        Some(tape) => {
            let xs = Tensor::cat(&[x, u], 1)?.flatten_all()?.to_vec1::<f32>()?;
            let qs = critic.forward_taped(&xs, n, tape)?;
            // ∂/∂q of mean (q − y)² as candle's backward forms it (as `algos::ac`).
            let rate = 1.0f32 * (1.0 / n as f64) as f32 + 0.0;
            let ys = y.flatten_all()?.to_vec1::<f32>()?;
            let dq: Vec<f32> = qs.iter().zip(&ys).map(|(&q, &y)| ((q - y) * rate) * 2.0 + 0.0).collect();
            let q = Tensor::from_slice(qs, (n, 1), x.device())?;
            let v = (&q - y)?.sqr()?.mean_all()?.to_scalar::<f32>()?;
            let grads = if v.is_finite() {
                critic.backward_taped(&xs, &dq, tape, Want::Params)?;
                Some(CriticGrads::Taped)
            } else {
                None
            };
            Ok((q, v, grads))
        }
        None => {
            let (q, v, grads) = super::reference::q_regression(critic, x, u, y)?;
            Ok((q, v, grads.map(CriticGrads::Graph)))
        }
    }
}

/// The actor's loss −mean Q(x, π) + `penalty` through the frozen critic, π the
/// actor's output (tracked), and the actor's gradients unless the loss is NaN/inf.
/// Without a tape: the reference on the graph.
pub fn q_ascent(
    critic: &Mlp,
    x: &Tensor,
    pi: &Tensor,
    penalty: &Tensor,
    tape: Option<&mut Tape>,
) -> Result<(f32, Option<GradStore>)> {
    let n = x.dim(0)?;
    match tape {
        Some(tape) => {
            // ∂/∂π of −mean Q(x, π) by hand: the action columns of the critic's
            // input gradient for ∂loss/∂Q = −1/B; the actor's graph then takes
            // Σ π ⊙ sg(that).
            let xs = Tensor::cat(&[x, &pi.detach()], 1)?.flatten_all()?.to_vec1::<f32>()?;
            let q = Tensor::from_slice(critic.forward_taped(&xs, n, tape)?, (n, 1), x.device())?;
            let v = ((q.mean_all()? * -1.0)? + penalty)?.to_scalar::<f32>()?;
            if !v.is_finite() {
                return Ok((v, None));
            }
            let dq = vec![(1.0f32 * -1.0 + 0.0) * (1.0 / n as f64) as f32 + 0.0; n];
            let dx = critic.backward_taped(&xs, &dq, tape, Want::Input)?;
            let (w, act) = (xs.len() / n, pi.dim(1)?);
            let g: Vec<f32> = dx.chunks_exact(w).flat_map(|row| row[w - act..].iter().copied()).collect();
            let g = Tensor::from_vec(g, (n, act), x.device())?;
            Ok((v, Some(((pi * g)?.sum_all()? + penalty)?.backward()?)))
        }
        None => super::reference::q_ascent(critic, x, pi, penalty),
    }
}
