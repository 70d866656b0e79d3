//! The hand-differentiated pass through an [`Mlp`]: forward on plain f32
//! slices keeping every activation in a [`Tape`], then backward from the
//! output's gradient to the parameters' ([`Want::Params`]) or to the input's
//! ([`Want::Input`]). The kernels are those of candle's graph ops
//! (`nets::fused`), called with the same operands in the same order, so the
//! values are bitwise those of `Mlp::forward` + `backward()` (the tests compare
//! bits); the difference is what it does not do: no graph, no zeroed gradient
//! buffer per node, no new tensors. Intermediate buffers may hold −0 where
//! candle's `0 + g` accumulation holds +0; no output differs.

use candle_core::{bail, Result, Var};

use super::mlp::Mlp;
use super::{f32_of, fused};

impl Mlp {
    /// The forward pass on plain slices (`x [bsz, in_dim]`), keeping every
    /// activation in `tape` for [`Mlp::backward_taped`]; returns the output
    /// `[bsz, out_dim]`. The same kernels and the same arithmetic as
    /// [`Mlp::forward`]: the values are bitwise those of the graph path.
    pub fn forward_taped<'t>(&self, x: &[f32], bsz: usize, tape: &'t mut Tape) -> Result<&'t [f32]> {
        let vars = self.param_refs();
        let guards: Vec<_> = vars.iter().map(|v| v.as_tensor().storage_and_layout()).collect();
        let p = guards.iter().map(|(s, l)| f32_of(s, l, "parameter")).collect::<Result<Vec<_>>>()?;
        if bsz == 0 {
            bail!("mlp: an empty batch");
        }
        tape.owner = None; // until this pass is whole
        tape.shape(self, bsz);
        let last = self.layers.len() - 1;
        let mut k = 0; // index of layer i's weight in `p`
        for i in 0..self.layers.len() {
            let (din, dout) = self.dims(i);
            let (below, here) = tape.post.split_at_mut(i);
            let input = if i == 0 { x } else { &below[i - 1] };
            if input.len() != bsz * din {
                bail!("mlp: input of {} values for [{bsz}, {din}]", input.len());
            }
            let (w, b) = (p[k], p[k + 1]);
            match self.norms.get(i) {
                Some(norm) if i < last => {
                    fused::linear_fwd(input, w, b, (bsz, din, dout), false, &mut tape.pre[i]);
                    let out = &mut here[0];
                    out.resize(bsz * dout, 0.0);
                    tape.stats[i].resize(2 * bsz, 0.0);
                    let (x, stats) = (&tape.pre[i], &mut tape.stats[i]);
                    fused::ln_relu_fwd(x, (p[k + 2], p[k + 3]), out, stats, dout, norm.eps as f32);
                    k += 4;
                }
                _ => {
                    fused::linear_fwd(input, w, b, (bsz, din, dout), i < last, &mut here[0]);
                    k += 2;
                }
            }
        }
        tape.owner = Some(self.layers[0].weight.id());
        Ok(&tape.post[last])
    }

    /// The backward pass from `dout`, the gradient of the output of the last
    /// [`Mlp::forward_taped`] on the same `x`: with [`Want::Params`] every
    /// parameter's gradient (into `tape.grads`, in [`Mlp::vars`] order; none
    /// for `x`), with [`Want::Input`] only the gradient of `x` (`[bsz, in_dim]`,
    /// returned; `tape.grads` is then scratch). Bitwise what candle's backward
    /// gives through [`Mlp::forward`] (`Grad::Track` or `Grad::Frozen`).
    pub fn backward_taped<'t>(&self, x: &[f32], dout: &[f32], tape: &'t mut Tape, want: Want) -> Result<&'t [f32]> {
        let vars = self.param_refs();
        let guards: Vec<_> = vars.iter().map(|v| v.as_tensor().storage_and_layout()).collect();
        let p = guards.iter().map(|(s, l)| f32_of(s, l, "parameter")).collect::<Result<Vec<_>>>()?;
        let last = self.layers.len() - 1;
        let bsz = tape.bsz;
        if tape.owner != Some(self.layers[0].weight.id()) {
            bail!("mlp: the tape holds no forward pass of this network");
        }
        if x.len() != bsz * self.dims(0).0 || dout.len() != bsz * self.dims(last).1 {
            bail!("mlp: input of {} and output gradient of {} values for batch {bsz}", x.len(), dout.len());
        }
        // `up`: the gradient of layer i's output; `lin`: of its Linear's output.
        let (mut up, mut lin) = (std::mem::take(&mut tape.up), std::mem::take(&mut tape.lin));
        let mut k = vars.len();
        for i in (0..self.layers.len()).rev() {
            let (din, dout_i) = self.dims(i);
            let n = bsz * dout_i;
            let norm = self.norms.get(i).filter(|_| i < last);
            k -= if norm.is_some() { 4 } else { 2 };
            let g: &[f32] = if i == last {
                dout
            } else if let Some(norm) = norm {
                lin.resize(n, 0.0);
                let (dg, rest) = tape.grads[k + 2..].split_at_mut(1);
                let y = (&tape.pre[i][..], &up[..n], &tape.post[i][..], p[k + 2], &tape.stats[i][..]);
                let (xhat, gxhat) = (&mut tape.xhat, &mut tape.gxhat);
                xhat.resize(dout_i, 0.0);
                gxhat.resize(dout_i, 0.0);
                let params = (&mut dg[0][..], &mut rest[0][..], want == Want::Params);
                fused::ln_relu_bwd(y, &mut lin, params, xhat, gxhat, dout_i, norm.eps as f32);
                &lin
            } else {
                fused::relu_bwd(&up[..n], &tape.post[i], &mut lin);
                &lin
            };
            if want == Want::Params {
                let input = if i == 0 { x } else { &tape.post[i - 1][..] };
                let (dw, db) = tape.grads[k..].split_at_mut(1);
                fused::linear_bwd_params(input, g, (bsz, din, dout_i), (&mut dw[0], &mut db[0]));
            }
            if i > 0 || want == Want::Input {
                // `g` may be `lin`; the input gradient goes to `up`, no longer read.
                let mut next = std::mem::take(&mut up);
                next.resize(bsz * din, 0.0);
                fused::linear_bwd_input(g, p[k], (bsz, din, dout_i), &mut next);
                up = next;
            }
        }
        (tape.up, tape.lin) = (up, lin);
        Ok(if want == Want::Input { &tape.up[..bsz * self.dims(0).0] } else { &[] })
    }

    /// [`Mlp::vars`] without the names or clones.
    fn param_refs(&self) -> Vec<&Var> {
        let mut out = Vec::with_capacity(4 * self.layers.len());
        for (i, l) in self.layers.iter().enumerate() {
            out.extend([&l.weight, &l.bias]);
            if let Some(n) = self.norms.get(i) {
                out.extend([&n.gamma, &n.beta]);
            }
        }
        out
    }

    /// (in, out) of Linear i.
    fn dims(&self, i: usize) -> (usize, usize) {
        let d = self.layers[i].weight.dims();
        (d[0], d[1])
    }
}

/// What [`Mlp::backward_taped`] computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Want {
    /// The parameters' gradients (a trained network).
    Params,
    /// The input's gradient only (a frozen network inside another's loss).
    Input,
}

/// Activations and gradients of one hand-differentiated pass through an
/// [`Mlp`] ([`Mlp::forward_taped`], [`Mlp::backward_taped`]). Its buffers are
/// kept between passes (a pass allocates only per-call lists of a few entries),
/// and one tape serves networks of any shape, one pass at a time.
#[derive(Default)]
pub struct Tape {
    /// The network whose forward pass the tape holds (its first weight).
    owner: Option<candle_core::TensorId>,
    bsz: usize,
    /// Linear i's output before its LayerNorm (layers with one).
    pre: Vec<Vec<f32>>,
    /// That LayerNorm's row moments (mean, 1/√(var + eps)), for the backward.
    stats: Vec<Vec<f32>>,
    /// Layer i's output (after LayerNorm+ReLU, ReLU, or the last Linear).
    post: Vec<Vec<f32>>,
    up: Vec<f32>,
    lin: Vec<f32>,
    xhat: Vec<f32>,
    gxhat: Vec<f32>,
    /// The parameters' gradients, in [`Mlp::vars`] order.
    pub grads: Vec<Vec<f32>>,
}

impl Tape {
    /// Sized for `mlp` at batch `bsz` (buffers are reused when they fit).
    fn shape(&mut self, mlp: &Mlp, bsz: usize) {
        let layers = mlp.layers.len();
        self.bsz = bsz;
        self.pre.resize_with(layers, Vec::new);
        self.stats.resize_with(layers, Vec::new);
        self.post.resize_with(layers, Vec::new);
        let sizes: Vec<usize> = mlp.param_refs().iter().map(|v| v.elem_count()).collect();
        self.grads.resize_with(sizes.len(), Vec::new);
        for (g, n) in self.grads.iter_mut().zip(sizes) {
            g.resize(n, 0.0);
        }
    }
}
