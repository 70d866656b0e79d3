//! The reference backward passes: each learner operation that training runs
//! on hand-differentiated tapes ([`super::tape`]), written plainly on candle's
//! graph with one `backward()`. Training never takes them; the tests hold the
//! taped operations to them bit for bit (`Backward::Graph` on an agent).
//!
//! | taped operation | its reference here |
//! |---|---|
//! | [`super::ddpg::q_regression`] | [`q_regression`] |
//! | [`super::ddpg::q_ascent`] | [`q_ascent`] |
//! | [`super::ensemble::Members::update`] | [`members_update`] |
//! | [`super::ensemble::q_ascent`] | [`ensemble_q_ascent`] |

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

use super::mlp::Mlp;
use super::{soft_update, Adam, CriticEnsemble, Grad};

/// Which backward pass an agent's updates take.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Backward {
    /// The hand-differentiated tapes: what every run trains with.
    #[default]
    Taped,
    /// candle's graph: the reference of this module (tests only).
    Graph,
}

/// The critic's regression mean (Q(x, u) − y)² on the graph: (Q, the loss,
/// its gradients unless the loss is NaN/inf).
pub fn q_regression(critic: &Mlp, x: &Tensor, u: &Tensor, y: &Tensor) -> Result<(Tensor, f32, Option<GradStore>)> {
    let q = critic.forward(&Tensor::cat(&[x, u], 1)?, Grad::Track)?;
    let loss = (&q - y)?.sqr()?.mean_all()?;
    let v = loss.to_scalar::<f32>()?;
    let grads = v.is_finite().then(|| loss.backward()).transpose()?;
    Ok((q, v, grads))
}

/// The actor's loss −mean Q(x, π) + `penalty` through the frozen critic, on
/// the graph: (the loss, the actor's gradients unless it is NaN/inf).
pub fn q_ascent(critic: &Mlp, x: &Tensor, pi: &Tensor, penalty: &Tensor) -> Result<(f32, Option<GradStore>)> {
    let q_pi = critic.forward(&Tensor::cat(&[x, pi], 1)?, Grad::Frozen)?;
    let loss = ((q_pi.mean_all()? * -1.0)? + penalty)?;
    let v = loss.to_scalar::<f32>()?;
    Ok((v, v.is_finite().then(|| loss.backward()).transpose()?))
}

/// Members lo..lo+opts.len() of a critic update through one graph: Σ of their
/// MSE(Q_m(x), y), one `backward()`, each member's Adam step and its target's
/// EMA by `tau`. (Σ losses, Σ mean Q).
pub fn members_update(
    (critics, targets): (&CriticEnsemble, &CriticEnsemble),
    (x, y): (&Tensor, &Tensor),
    tau: f64,
    lo: usize,
    opts: &mut [Adam],
) -> Result<(f64, f64)> {
    let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
    for k in lo..lo + opts.len() {
        let q = critics.forward_member(k, x, Grad::Track)?;
        qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
        let l = (q - y)?.sqr()?.mean_all()?;
        super::add_to(&mut total, l)?;
    }
    let Some(total) = total else { return Ok((0.0, 0.0)) };
    let grads = total.backward()?;
    for (k, opt) in opts.iter_mut().enumerate() {
        opt.step(&grads)?;
        soft_update(&critics.member_vars(lo + k), &targets.member_vars(lo + k), tau)?;
    }
    Ok((total.to_scalar::<f32>()? as f64, qsum))
}

/// The ensemble's actor loss −mean over members and batch of Q_m(obs, a) on
/// the graph (`split`: the members' halves summed apart, then the actor's
/// backward from Σ a ⊙ sg(∂loss/∂a), the order of the taped two-thread path):
/// (the loss, the actor's gradients unless it is NaN/inf).
pub fn ensemble_q_ascent(
    critics: &CriticEnsemble,
    obs: &Tensor,
    a: &Tensor,
    split: bool,
) -> Result<(f64, Option<GradStore>)> {
    let n = critics.len();
    if !split {
        let all: Vec<usize> = (0..n).collect();
        let loss = critics.forward_members(obs, a, &all, Grad::Frozen)?.mean_all()?.neg()?;
        let v = loss.to_scalar::<f32>()? as f64;
        return Ok((v, v.is_finite().then(|| loss.backward()).transpose()?));
    }
    let bsz = obs.dim(0)?;
    let a_leaf = Var::from_tensor(&a.detach())?;
    let x = CriticEnsemble::input(obs, a_leaf.as_tensor())?;
    let half = |lo: usize, hi: usize| -> Result<(f32, Tensor)> {
        let mut total: Option<Tensor> = None;
        for m in lo..hi {
            let q = critics.forward_member(m, &x, Grad::Frozen)?.sum_all()?;
            super::add_to(&mut total, q)?;
        }
        let total = total.expect("non-empty half");
        let g = total.backward()?;
        let g = g.get(a_leaf.as_tensor()).expect("the gradient reaches the action").clone();
        Ok((total.to_scalar::<f32>()?, g))
    };
    let ((s1, g1), (s2, g2)) = (half(0, n / 2)?, half(n / 2, n)?);
    let scale = -1.0 / (n * bsz) as f64;
    let g = ((g1 + g2)? * scale)?;
    let v = (s1 + s2) as f64 * scale;
    Ok((v, v.is_finite().then(|| (a * g)?.sum_all()?.backward()).transpose()?))
}
