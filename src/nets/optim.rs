//! Adam (PyTorch's `torch.optim.Adam` update, weight decay 0 by default) and
//! gradient-norm clipping.
//!
//! The update runs in place on each `Var`'s storage in one fused loop per
//! parameter (m, v kept as plain `Vec<f32>`): no temporaries, none of the ~10
//! tensor ops per parameter of candle-nn's `AdamW`. Parameters whose gradient
//! is absent are skipped, as in PyTorch.

use std::cell::RefCell;

use candle_core::backprop::GradStore;
use candle_core::{bail, CpuStorage, InplaceOp1, Layout, Result, Tensor, Var};

use super::with_f32;

#[derive(Clone, Copy, Debug)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// L2 penalty added to the gradient (`torch.optim.Adam` semantics); 0 in the course.
    pub weight_decay: f64,
}

impl AdamConfig {
    pub fn new(lr: f64) -> Self {
        Self { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 }
    }
}

pub struct Adam {
    cfg: AdamConfig,
    vars: Vec<Var>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    /// Steps taken per parameter (PyTorch keeps the count per parameter too).
    t: Vec<u64>,
}

/// Per-step constants of the update, f32.
#[derive(Clone, Copy)]
struct AdamHyper {
    beta1: f32,
    beta2: f32,
    /// 1 − β, computed in f64 (1 − 0.999 in f32 is off by 1.3e-5 relative).
    one_minus_beta1: f32,
    one_minus_beta2: f32,
    /// Learning rate over bias correction 1.
    step_size: f32,
    /// √(bias correction 2).
    bc2_sqrt: f32,
    eps: f32,
    weight_decay: f32,
    grad_scale: f32,
}

struct AdamStep<'a> {
    grad: &'a [f32],
    state: RefCell<(&'a mut [f32], &'a mut [f32])>,
    h: AdamHyper,
    /// A target network's copy of the parameter and τ: θ̄ ← (1 − τ)·θ̄ + τ·θ
    /// right after the step, in the same loop (as `nets::soft_update` after it).
    ema: Option<(&'a Var, f32)>,
}

/// The fused step's inner half: run on the target's storage, with the parameter's.
struct AdamEmaStep<'a, 's, 'p> {
    step: &'s AdamStep<'a>,
    p: RefCell<&'p mut [f32]>,
    tau: f32,
}

impl InplaceOp1 for AdamEmaStep<'_, '_, '_> {
    fn name(&self) -> &'static str {
        "adam-ema-step"
    }

    fn cpu_fwd(&self, storage: &mut CpuStorage, layout: &Layout) -> Result<()> {
        let t = super::f32_mut(storage, layout, "target")?;
        let mut p = self.p.borrow_mut();
        let mut state = self.step.state.borrow_mut();
        let (m, v) = &mut *state;
        if t.len() != p.len() {
            bail!("ema: {} target vs {} online elements", t.len(), p.len());
        }
        adam_ema_kernel(&mut p, self.step.grad, (m, v), t, &self.step.h, self.tau);
        Ok(())
    }
}

impl InplaceOp1 for AdamStep<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }

    fn cpu_fwd(&self, storage: &mut CpuStorage, layout: &Layout) -> Result<()> {
        let p = super::f32_mut(storage, layout, "param")?;
        if p.len() != self.grad.len() || self.state.borrow().0.len() != p.len() {
            bail!("adam: param {} vs grad {} elements", p.len(), self.grad.len());
        }
        if let Some((target, tau)) = self.ema {
            return target.as_tensor().inplace_op1(&AdamEmaStep { step: self, p: RefCell::new(p), tau });
        }
        let mut state = self.state.borrow_mut();
        let (m, v) = &mut *state;
        adam_kernel(p, self.grad, m, v, &self.h);
        Ok(())
    }
}

crate::nets::fused::multiversion!(adam_kernel => adam_kernel_imp(
    p: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], h: &AdamHyper));

crate::nets::fused::multiversion!(adam_ema_kernel => adam_ema_kernel_imp(
    p: &mut [f32], grad: &[f32], mv: (&mut [f32], &mut [f32]), t: &mut [f32], h: &AdamHyper, tau: f32));

/// One parameter element's update (PyTorch's order of operations).
#[inline(always)]
fn adam_elem(p: &mut f32, g: f32, m: &mut f32, v: &mut f32, h: &AdamHyper) {
    let g = g * h.grad_scale + h.weight_decay * *p;
    *m = h.beta1 * *m + h.one_minus_beta1 * g;
    *v = h.beta2 * *v + h.one_minus_beta2 * g * g;
    *p -= h.step_size * *m / (v.sqrt() / h.bc2_sqrt + h.eps);
}

#[inline(always)]
fn adam_kernel_imp(p: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], h: &AdamHyper) {
    for (((p, &g), m), v) in p.iter_mut().zip(grad).zip(m.iter_mut()).zip(v.iter_mut()) {
        adam_elem(p, g, m, v, h);
    }
}

/// The step, then the target's EMA with the new value, elementwise in one loop.
#[inline(always)]
fn adam_ema_kernel_imp(
    p: &mut [f32],
    grad: &[f32],
    (m, v): (&mut [f32], &mut [f32]),
    t: &mut [f32],
    h: &AdamHyper,
    tau: f32,
) {
    let keep = 1.0 - tau;
    let elems = p.iter_mut().zip(grad).zip(m.iter_mut()).zip(v.iter_mut()).zip(t.iter_mut());
    for ((((p, &g), m), v), t) in elems {
        adam_elem(p, g, m, v, h);
        *t = keep * *t + tau * *p;
    }
}

impl Adam {
    pub fn new(vars: Vec<Var>, cfg: AdamConfig) -> Self {
        let m = vars.iter().map(|v| vec![0f32; v.elem_count()]).collect();
        let v = vars.iter().map(|v| vec![0f32; v.elem_count()]).collect();
        let t = vec![0; vars.len()];
        Self { cfg, vars, m, v, t }
    }

    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// First and second moments and step counts, one entry per parameter.
    pub fn state(&self) -> (&[Vec<f32>], &[Vec<f32>], &[u64]) {
        (&self.m, &self.v, &self.t)
    }

    /// Restore what [`Adam::state`] returned (same parameters, same sizes).
    pub fn set_state(&mut self, m: Vec<Vec<f32>>, v: Vec<Vec<f32>>, t: Vec<u64>) -> Result<()> {
        let n = self.vars.len();
        if m.len() != n || v.len() != n || t.len() != n {
            bail!("adam state for {}/{}/{} parameters, optimiser has {n}", m.len(), v.len(), t.len());
        }
        for (i, var) in self.vars.iter().enumerate() {
            if m[i].len() != var.elem_count() || v[i].len() != var.elem_count() {
                bail!("adam state of parameter {i}: {} values, parameter has {}", m[i].len(), var.elem_count());
            }
        }
        (self.m, self.v, self.t) = (m, v, t);
        Ok(())
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// One step with the gradients in `grads`.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step_scaled(&[grads], 1.0)
    }

    /// One step, each parameter's gradient looked up in any of `grads` (e.g. the
    /// stores of an ensemble split over threads) and multiplied by `grad_scale`
    /// (a clip factor from [`clip_grad_norm`]).
    pub fn step_scaled(&mut self, grads: &[&GradStore], grad_scale: f64) -> Result<()> {
        for i in 0..self.vars.len() {
            let Some(g) = grads.iter().find_map(|s| s.get(self.vars[i].as_tensor())) else {
                continue;
            };
            let g = g.contiguous()?;
            with_f32(&g, |grad| self.step_param(i, grad, grad_scale, None))??;
        }
        Ok(())
    }

    /// One step with every parameter's gradient given as a slice, in
    /// [`Adam::vars`] order (a hand-differentiated pass, `nets::tape::Tape`),
    /// then θ̄ ← (1 − τ)·θ̄ + τ·θ of `targets` (same order) in the same loop:
    /// the values of `step` followed by `nets::soft_update`.
    pub fn step_slices_ema(&mut self, grads: &[Vec<f32>], targets: &[Var], tau: f64) -> Result<()> {
        if grads.len() != self.vars.len() || targets.len() != self.vars.len() {
            bail!("adam: {} gradients, {} targets for {} parameters", grads.len(), targets.len(), self.vars.len());
        }
        for (i, (g, t)) in grads.iter().zip(targets).enumerate() {
            if t.id() == self.vars[i].id() {
                bail!("ema: a parameter is its own target");
            }
            self.step_param(i, g, 1.0, Some((t, tau as f32)))?;
        }
        Ok(())
    }

    /// One step with every parameter's gradient given as a slice, in
    /// [`Adam::vars`] order (a hand-differentiated pass): the values of `step`.
    pub fn step_slices(&mut self, grads: &[Vec<f32>]) -> Result<()> {
        if grads.len() != self.vars.len() {
            bail!("adam: {} gradients for {} parameters", grads.len(), self.vars.len());
        }
        for (i, g) in grads.iter().enumerate() {
            self.step_param(i, g, 1.0, None)?;
        }
        Ok(())
    }

    /// The update of parameter i with gradient `grad` (scaled by `grad_scale`).
    fn step_param(&mut self, i: usize, grad: &[f32], grad_scale: f64, ema: Option<(&Var, f32)>) -> Result<()> {
        let c = self.cfg;
        // The count moves only once the step is taken (a refused step leaves it).
        let t = (self.t[i] + 1) as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2 = 1.0 - c.beta2.powi(t);
        let (m, v) = (&mut self.m[i], &mut self.v[i]);
        let op = AdamStep {
            grad,
            state: RefCell::new((m.as_mut_slice(), v.as_mut_slice())),
            h: AdamHyper {
                beta1: c.beta1 as f32,
                beta2: c.beta2 as f32,
                one_minus_beta1: (1.0 - c.beta1) as f32,
                one_minus_beta2: (1.0 - c.beta2) as f32,
                step_size: (c.lr / bc1) as f32,
                bc2_sqrt: bc2.sqrt() as f32,
                eps: c.eps as f32,
                weight_decay: c.weight_decay as f32,
                grad_scale: grad_scale as f32,
            },
            ema,
        };
        self.vars[i].as_tensor().inplace_op1(&op)?;
        self.t[i] += 1;
        Ok(())
    }
}

/// Global L2 norm of the gradients of `vars` present in `grads`.
pub fn grad_norm(grads: &GradStore, vars: &[Var]) -> Result<f64> {
    let mut sq = 0f64;
    for var in vars {
        if let Some(g) = grads.get(var.as_tensor()) {
            let g: Tensor = g.contiguous()?;
            sq += with_f32(&g, |s| s.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>())?;
        }
    }
    Ok(sq.sqrt())
}

/// `torch.nn.utils.clip_grad_norm_`: returns (total norm, scale) where
/// scale = min(1, max_norm / (norm + 1e-6)); pass the scale to
/// [`Adam::step_scaled`]. A NaN or infinite norm is an error (PyTorch's
/// `error_if_nonfinite=True`): no scale can make such a step finite, and
/// `min(1, NaN)` would pass it on with scale 1.
pub fn clip_grad_norm(grads: &GradStore, vars: &[Var], max_norm: f64) -> Result<(f64, f64)> {
    let norm = grad_norm(grads, vars)?;
    if !norm.is_finite() {
        bail!("grad_norm is {norm}: training diverged (NaN/inf in a gradient)");
    }
    Ok((norm, (max_norm / (norm + 1e-6)).min(1.0)))
}

/// Gradients of several losses summed per parameter (a course cadence: one
/// optimiser step per epoch over the minibatches' gradients). [`GradSum::total`]
/// gives them back as one [`GradStore`], the gradients of the surrogate
/// Σ_v ⟨v, sg(g_v)⟩, so clipping and Adam take them as they take any other.
pub struct GradSum<'a> {
    vars: &'a [Var],
    acc: Vec<Option<Tensor>>,
}

impl<'a> GradSum<'a> {
    pub fn new(vars: &'a [Var]) -> Self {
        GradSum { vars, acc: vec![None; vars.len()] }
    }

    /// Adds each variable's gradient in `grads` (those without one are skipped).
    pub fn add(&mut self, grads: &GradStore) -> Result<()> {
        for (slot, var) in self.acc.iter_mut().zip(self.vars) {
            if let Some(g) = grads.get(var.as_tensor()) {
                *slot = Some(match slot.take() {
                    Some(s) => (s + g)?,
                    None => g.clone(),
                });
            }
        }
        Ok(())
    }

    /// The summed gradients (`None` when no variable got one).
    pub fn total(self) -> Result<Option<GradStore>> {
        let mut total: Option<Tensor> = None;
        for (g, var) in self.acc.iter().zip(self.vars) {
            if let Some(g) = g {
                let term = (var.as_tensor() * g.detach())?.sum_all()?;
                super::add_to(&mut total, term)?;
            }
        }
        total.map(|t| t.backward()).transpose()
    }
}
