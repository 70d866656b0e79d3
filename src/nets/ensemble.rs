//! The critic ensemble's two learner operations of the off-policy actor-critic
//! (`algos::ac`), on the members' hand-differentiated tapes (without tapes:
//! on candle's graph, [`super::reference`]; bitwise the same, the tests compare
//! them): the members' regression onto a shared target with each member's Adam
//! step and EMA ([`Members::update`]), and the actor's loss through the frozen
//! ensemble ([`q_ascent`], from the summed action gradient [`action_grad`]),
//! on one thread or on two.

use candle_core::{Device, Tensor};

use super::tape::{Tape, Want};
use candle_core::backprop::GradStore;

use super::{Adam, CriticEnsemble};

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
    /// Members lo..lo+opts.len(): each member's MSE(Q_m, y) through `tape`,
    /// its Adam step and its target's EMA; (Σ losses, Σ mean Q). Without a
    /// tape: the reference on the graph ([`super::reference::members_update`]).
    pub fn update(&self, lo: usize, opts: &mut [Adam], tape: Option<&mut Tape>) -> candle_core::Result<(f64, f64)> {
        let Some(tape) = tape else {
            return super::reference::members_update(
                (self.critics, self.targets),
                (self.x, self.y),
                self.tau,
                lo,
                opts,
            );
        };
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
            super::add_to(&mut total, l)?;
            member.backward_taped(&self.xs, &dq, tape, Want::Params)?;
            opt.step_slices_ema(&tape.grads, &self.targets.member_vars(lo + k), self.tau)?;
        }
        let Some(total) = total else { return Ok((0.0, 0.0)) };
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

/// The actor's loss −mean over members and batch of Q_m(obs, a) through the
/// frozen critics, `a` = π(obs) tracked in the actor's graph: (the loss, the
/// actor's gradients unless it is NaN/inf). ∂loss/∂a comes from the members'
/// taped input gradients, then the actor's backward from Σ a ⊙ sg(∂loss/∂a).
/// `split` (two members or more): the members' halves on the two threads of
/// [`super::join`], one tape each. Without tapes: the reference on the graph
/// ([`super::reference::ensemble_q_ascent`]).
pub fn q_ascent(
    critics: &CriticEnsemble,
    obs: &Tensor,
    a: &Tensor,
    split: bool,
    tapes: Option<&mut [Tape]>,
) -> candle_core::Result<(f64, Option<GradStore>)> {
    let Some(tapes) = tapes else { return super::reference::ensemble_q_ascent(critics, obs, a, split) };
    let (n, bsz) = (critics.len(), obs.dim(0)?);
    let xs = CriticEnsemble::input(obs, &a.detach())?.flatten_all()?.to_vec1::<f32>()?;
    if !split {
        // loss = −mean over [N, B] of Q: each Q's gradient is (0 − 1)·(1/NB) + 0.
        let dq = (0.0f32 - 1.0) * (1.0 / (n * bsz) as f64) as f32 + 0.0;
        let (g, qs) = action_grad(critics, &xs, bsz, 0..n, dq, &mut tapes[0])?;
        let v = Tensor::stack(&qs, 0)?.mean_all()?.neg()?.to_scalar::<f32>()? as f64;
        return Ok((v, v.is_finite().then(|| (a * g)?.sum_all()?.backward()).transpose()?));
    }
    // Σ_{m in half} Σ_b Q_m and its gradient with respect to a.
    let xs = &xs;
    let half = move |lo: usize, hi: usize, tape: &mut Tape| -> candle_core::Result<(f32, Tensor)> {
        let (g, qs) = action_grad(critics, xs, bsz, lo..hi, 1.0, tape)?;
        let mut total: Option<Tensor> = None;
        for q in qs {
            let q = q.sum_all()?;
            super::add_to(&mut total, q)?;
        }
        Ok((total.expect("non-empty half").to_scalar::<f32>()?, g))
    };
    let (t1, t2) = tapes.split_at_mut(1);
    let (r1, r2) = super::join(|| half(0, n / 2, &mut t1[0]), || half(n / 2, n, &mut t2[0]));
    let ((s1, g1), (s2, g2)) = (r1?, r2?);
    let scale = -1.0 / (n * bsz) as f64;
    let g = ((g1 + g2)? * scale)?;
    let v = (s1 + s2) as f64 * scale;
    Ok((v, v.is_finite().then(|| (a * g)?.sum_all()?.backward()).transpose()?))
}
