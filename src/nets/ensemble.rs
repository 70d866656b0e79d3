//! The critic ensemble's two learner operations of the off-policy actor-critic
//! (`algos::ac`), each on candle's graph or on the members' hand-differentiated
//! tapes (bitwise the same: the tests compare them): the members' regression
//! onto a shared target with each member's Adam step and EMA ([`Members`]),
//! and the ensemble's summed action gradient ([`action_grad`]).

use candle_core::{Device, Tensor};

use super::tape::{Tape, Want};
use super::{soft_update, Adam, CriticEnsemble, Grad};

/// What a critic update's members share: the networks, the input
/// `x = concat(obs, act)` and the target `y` (tensors, and as slices).
pub struct Members<'a> {
    pub critics: &'a CriticEnsemble,
    pub targets: &'a CriticEnsemble,
    pub x: &'a Tensor,
    pub y: &'a Tensor,
    pub xs: Vec<f32>,
    pub ys: Vec<f32>,
    pub tau: f64,
}

impl Members<'_> {
    /// Members lo..lo+opts.len(), each through its tape: (Σ losses, Σ mean Q).
    pub fn update_taped(&self, lo: usize, opts: &mut [Adam], tape: &mut Tape) -> candle_core::Result<(f64, f64)> {
        let bsz = self.ys.len();
        // ∂/∂q of mean (q − y)² as candle's backward forms it: the mean's
        // gradient 1·(1/B) + 0, times (q − y), times 2, plus 0.
        let r = 1.0f32 * (1.0 / bsz as f64) as f32 + 0.0;
        let mut dq = vec![0f32; bsz];
        let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
        for (k, opt) in opts.iter_mut().enumerate() {
            let member = self.critics.member(lo + k);
            let q = member.forward_taped(&self.xs, bsz, tape)?;
            for ((d, &q), &y) in dq.iter_mut().zip(q).zip(&self.ys) {
                *d = ((q - y) * r) * 2.0 + 0.0;
            }
            // The loss and mean Q from the same candle ops as the graph path.
            let q = Tensor::from_slice(q, (bsz, 1), self.x.device())?;
            qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
            let l = (q - self.y)?.sqr()?.mean_all()?;
            total = Some(match total {
                None => l,
                Some(t) => (t + l)?,
            });
            member.backward_taped(&self.xs, &dq, tape, Want::Params)?;
            opt.step_slices_ema(&tape.grads, &self.targets.member_vars(lo + k), self.tau)?;
        }
        let Some(total) = total else { return Ok((0.0, 0.0)) };
        Ok((total.to_scalar::<f32>()? as f64, qsum))
    }

    /// The same through one candle graph and `backward()`.
    pub fn update_graph(&self, lo: usize, opts: &mut [Adam]) -> candle_core::Result<(f64, f64)> {
        let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
        for m in lo..lo + opts.len() {
            let q = self.critics.forward_member(m, self.x, Grad::Track)?;
            qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
            let l = (q - self.y)?.sqr()?.mean_all()?;
            total = Some(match total {
                None => l,
                Some(t) => (t + l)?,
            });
        }
        let Some(total) = total else { return Ok((0.0, 0.0)) };
        let grads = total.backward()?;
        for (k, opt) in opts.iter_mut().enumerate() {
            opt.step(&grads)?;
            soft_update(&self.critics.member_vars(lo + k), &self.targets.member_vars(lo + k), self.tau)?;
        }
        Ok((total.to_scalar::<f32>()? as f64, qsum))
    }
}

/// Σ over `members` of ∂(Σ_b dq·Q_m)/∂a at `xs = concat(obs, a)` (`[bsz, act]`;
/// the members' input gradients summed last member first, the order in which
/// candle's backward accumulates them), and each member's Q (`[bsz, 1]`, in
/// member order).
pub fn action_grad(
    critics: &CriticEnsemble,
    xs: &[f32],
    bsz: usize,
    members: std::ops::Range<usize>,
    dq: f32,
    tape: &mut Tape,
) -> candle_core::Result<(Tensor, Vec<Tensor>)> {
    let dq = vec![dq; bsz];
    let (mut acc, mut qs): (Vec<f32>, Vec<Tensor>) = (Vec::new(), Vec::new());
    for m in members.rev() {
        let member = critics.member(m);
        let q = member.forward_taped(xs, bsz, tape)?;
        qs.push(Tensor::from_slice(q, (bsz, 1), &Device::Cpu)?);
        let dx = member.backward_taped(xs, &dq, tape, Want::Input)?;
        if acc.is_empty() {
            acc = dx.iter().map(|&v| 0.0 + v).collect();
        } else {
            for (s, &v) in acc.iter_mut().zip(dx) {
                *s += v;
            }
        }
    }
    qs.reverse();
    let cols = xs.len() / bsz;
    let obs_dim = critics.config().obs_dim;
    let g: Vec<f32> = acc.chunks_exact(cols).flat_map(|row| row[obs_dim..].iter().copied()).collect();
    Ok((Tensor::from_vec(g, (bsz, cols - obs_dim), &Device::Cpu)?, qs))
}
