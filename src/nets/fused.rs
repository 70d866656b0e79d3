//! Fused CPU kernels with hand-written backward passes: `Linear(+ReLU)` and
//! `LayerNorm+ReLU`, one graph node each.
//!
//! Why: candle's backward allocates a zeroed buffer and adds into it for every
//! node, its bias-gradient reduction over the batch dimension is strided and
//! slow, and the ReLU backward alone costs four passes. Each op here is one
//! forward and one backward pass (the matmuls through `gemm` directly). The
//! values and gradients equal the primitive-op composition
//! (`tests/it/fused.rs` checks both against it; the primitive path stays
//! available as `Mlp::forward_reference`).
//!
//! Shapes: `x [B, in]`, `w [in, out]`, `b [out]` → `[B, out]`;
//! `layer_norm_relu`: `x [B, H]`, `gamma`, `beta` `[H]` → `[B, H]`.

use candle_core::{bail, CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};
use gemm::{gemm, Parallelism};

use super::{f32_ref, with_f32};

fn parallelism() -> Parallelism {
    match candle_core::utils::get_num_threads() {
        0 | 1 => Parallelism::None,
        n => Parallelism::Rayon(n),
    }
}

/// `dst[m×n] (+)= lhs · rhs` with explicit (row, column) strides of the operands.
#[allow(clippy::too_many_arguments)] // mirrors gemm's own signature, private
fn matmul(
    dst: &mut [f32],
    accumulate: bool,
    (m, n, k): (usize, usize, usize),
    lhs: &[f32],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (usize, usize),
) {
    assert!(dst.len() >= m * n);
    assert!(m == 0 || k == 0 || lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs);
    assert!(n == 0 || k == 0 || rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs);
    // SAFETY: the bounds above keep every access of gemm inside the slices.
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism(),
        )
    }
}

/// The three products of a `Linear` layer `x [B, in] · w [in, out]`, each
/// with its own operand layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Product {
    /// `dst [B, out] += x · w` (`dst` holds the bias rows).
    Forward,
    /// `dst [B, in] = g · wᵀ`, `g [B, out]`.
    InputGrad,
    /// `dst [in, out] = xᵀ · g`.
    WeightGrad,
}

/// One of a Linear layer's products, `dims` = (B, in, out); operands as in
/// [`Product`]'s variants (`lhs` first). The layers' passes go through here,
/// and so does `bench learner`'s GEMM floor, which times these calls alone.
pub fn product(kind: Product, lhs: &[f32], rhs: &[f32], (bsz, din, dout): (usize, usize, usize), dst: &mut [f32]) {
    match kind {
        Product::Forward => matmul(dst, true, (bsz, dout, din), lhs, (din, 1), rhs, (dout, 1)),
        Product::InputGrad => matmul(dst, false, (bsz, din, dout), lhs, (dout, 1), rhs, (1, dout)),
        Product::WeightGrad => matmul(dst, false, (din, dout, bsz), lhs, (1, din), rhs, (dout, 1)),
    }
}

/// Σ over rows of a `[rows, cols]` matrix into `out [cols]` (added).
fn col_sum_into(out: &mut [f32], m: &[f32], cols: usize) {
    for row in m.chunks_exact(cols) {
        for (o, &v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// `y = x·w + b` (then ReLU with `relu`) for `x [B, in]`, `w [in, out]`, `b [out]`;
/// `y` is cleared and refilled with `[B, out]`. The one implementation of the
/// forward, shared by the `linear` node and `nets::tape`.
pub(super) fn linear_fwd(
    x: &[f32],
    w: &[f32],
    b: &[f32],
    (bsz, din, dout): (usize, usize, usize),
    relu: bool,
    y: &mut Vec<f32>,
) {
    y.clear();
    for _ in 0..bsz {
        y.extend_from_slice(b);
    }
    product(Product::Forward, x, w, (bsz, din, dout), y);
    if relu {
        for v in y.iter_mut() {
            *v = v.max(0.0);
        }
    }
}

/// `out = g ⊙ 1[y > 0]`: the gradient through a ReLU whose output is `y`
/// (`out` cleared and refilled).
pub(super) fn relu_bwd(g: &[f32], y: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend(g.iter().zip(y).map(|(&g, &y)| if y > 0.0 { g } else { 0.0 }));
}

/// `dx [B, in] = g · wᵀ` for a Linear's output gradient `g [B, out]` (overwritten).
pub(super) fn linear_bwd_input(g: &[f32], w: &[f32], (bsz, din, dout): (usize, usize, usize), dx: &mut [f32]) {
    product(Product::InputGrad, g, w, (bsz, din, dout), dx);
}

/// `dw [in, out] = xᵀ · g` and `db [out] = Σ_rows g` (both overwritten).
pub(super) fn linear_bwd_params(
    x: &[f32],
    g: &[f32],
    (bsz, din, dout): (usize, usize, usize),
    (dw, db): (&mut [f32], &mut [f32]),
) {
    product(Product::WeightGrad, x, g, (bsz, din, dout), dw);
    db.fill(0.0);
    col_sum_into(db, g, dout);
}

/// `y = relu(LayerNorm(x)·gamma + beta)` row by row, `x, y [B, h]`; each
/// row's (mean, 1/√(var + eps)) go to `stats [B, 2]` unless it is empty.
pub(super) fn ln_relu_fwd(
    x: &[f32],
    (gamma, beta): (&[f32], &[f32]),
    y: &mut [f32],
    stats: &mut [f32],
    h: usize,
    eps: f32,
) {
    kernels::ln_relu_fwd(x, gamma, beta, y, stats, h, eps);
}

/// The LayerNorm+ReLU backward: `dx` from the output gradient `g`, the input `x`
/// and output `y`; with `params`, `dgamma` and `dbeta` overwritten (without,
/// left as they are: a frozen layer's); `xhat`, `gxhat` are `[h]` scratch.
/// `stats`: the forward's row moments ([`ln_relu_fwd`]), or empty to recompute them
/// (the same values either way).
#[allow(clippy::too_many_arguments)] // the kernel's operands, private to nets
pub(super) fn ln_relu_bwd(
    (x, g, y, gamma, stats): (&[f32], &[f32], &[f32], &[f32], &[f32]),
    dx: &mut [f32],
    (dgamma, dbeta, params): (&mut [f32], &mut [f32], bool),
    xhat: &mut [f32],
    gxhat: &mut [f32],
    h: usize,
    eps: f32,
) {
    if params {
        dgamma.fill(0.0);
        dbeta.fill(0.0);
    }
    let mut bufs = LnBwd { dx, dgamma, dbeta, xhat, gxhat };
    kernels::ln_relu_bwd(x, (g, y, gamma, stats), &mut bufs, h, eps, params);
}

struct LinearOp {
    relu: bool,
    param_grads: bool,
}

impl CustomOp3 for LinearOp {
    fn name(&self) -> &'static str {
        if self.relu {
            "linear-relu"
        } else {
            "linear"
        }
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, w, b) = (f32_ref(s1, l1, "x")?, f32_ref(s2, l2, "w")?, f32_ref(s3, l3, "b")?);
        let (bsz, din) = l1.shape().dims2()?;
        let (win, dout) = l2.shape().dims2()?;
        if win != din || b.len() != dout {
            bail!("linear: x {:?}, w {:?}, b {:?}", l1.dims(), l2.dims(), l3.dims());
        }
        let mut y = Vec::with_capacity(bsz * dout);
        linear_fwd(x, w, b, (bsz, din, dout), self.relu, &mut y);
        Ok((CpuStorage::F32(y), Shape::from((bsz, dout))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (bsz, din) = x.dims2()?;
        let dout = w.dim(1)?;
        let grad = grad.contiguous()?;
        // g = grad ⊙ 1[y > 0] for the fused ReLU.
        let g: Vec<f32> = with_f32(&grad, |g| {
            if self.relu {
                with_f32(res, |y| {
                    let mut out = Vec::with_capacity(g.len());
                    relu_bwd(g, y, &mut out);
                    out
                })
            } else {
                Ok(g.to_vec())
            }
        })??;
        // dx only where the input is itself in the graph (not for data batches).
        let dx = if x.track_op() {
            let mut dx = vec![0f32; bsz * din];
            with_f32(w, |w| linear_bwd_input(&g, w, (bsz, din, dout), &mut dx))?;
            Some(Tensor::from_vec(dx, (bsz, din), x.device())?)
        } else {
            None
        };
        if !self.param_grads {
            return Ok((dx, None, None));
        }
        let x = x.contiguous()?;
        let (mut dw, mut db) = (vec![0f32; din * dout], vec![0f32; dout]);
        with_f32(&x, |x| linear_bwd_params(x, &g, (bsz, din, dout), (&mut dw, &mut db)))?;
        Ok((dx, Some(Tensor::from_vec(dw, (din, dout), x.device())?), Some(Tensor::from_vec(db, dout, x.device())?)))
    }
}

/// `x · w + b`, optionally followed by ReLU, as one node. With
/// `param_grads = false` the backward pass returns no gradient for `w`, `b`
/// (they are frozen: targets, the critic inside the actor loss).
pub fn linear(x: &Tensor, w: &Tensor, b: &Tensor, relu: bool, param_grads: bool) -> Result<Tensor> {
    x.contiguous()?.apply_op3(w, b, LinearOp { relu, param_grads })
}

struct LayerNormRelu {
    eps: f32,
    param_grads: bool,
}

impl CustomOp3 for LayerNormRelu {
    fn name(&self) -> &'static str {
        "layer-norm-relu"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, gamma, beta) = (f32_ref(s1, l1, "x")?, f32_ref(s2, l2, "gamma")?, f32_ref(s3, l3, "beta")?);
        let (bsz, h) = l1.shape().dims2()?;
        if gamma.len() != h || beta.len() != h {
            bail!("layer_norm: x {:?}, gamma {:?}, beta {:?}", l1.dims(), l2.dims(), l3.dims());
        }
        let mut y = vec![0f32; bsz * h];
        ln_relu_fwd(x, (gamma, beta), &mut y, &mut [], h, self.eps);
        Ok((CpuStorage::F32(y), Shape::from((bsz, h))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        gamma: &Tensor,
        _beta: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (bsz, h) = x.dims2()?;
        let (x, grad) = (x.contiguous()?, grad.contiguous()?);
        let mut dx = vec![0f32; bsz * h];
        let mut dgamma = vec![0f32; h];
        let mut dbeta = vec![0f32; h];
        let mut xhat = vec![0f32; h];
        let mut gxhat = vec![0f32; h];
        with_f32(&x, |x| {
            with_f32(&grad, |g| {
                with_f32(res, |y| {
                    with_f32(gamma, |gm| {
                        ln_relu_bwd(
                            (x, g, y, gm, &[]),
                            &mut dx,
                            (&mut dgamma, &mut dbeta, self.param_grads),
                            &mut xhat,
                            &mut gxhat,
                            h,
                            self.eps,
                        )
                    })
                })
            })
        })????;
        let dev = x.device();
        let dx = Tensor::from_vec(dx, (bsz, h), dev)?;
        if !self.param_grads {
            return Ok((Some(dx), None, None));
        }
        Ok((Some(dx), Some(Tensor::from_vec(dgamma, h, dev)?), Some(Tensor::from_vec(dbeta, h, dev)?)))
    }
}

/// Generates `$vis fn $name` that dispatches at run time between
/// `#[target_feature]` builds of the `#[inline(always)]` body `$imp`.
macro_rules! multiversion {
    ($vis:vis $name:ident => $imp:ident ($($a:ident : $t:ty),*)) => {
        $vis fn $name($($a: $t),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn v4($($a: $t),*) {
                    $imp($($a),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn v3($($a: $t),*) {
                    $imp($($a),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the features v4 was compiled for.
                    return unsafe { v4($($a),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: as above, for v3.
                    return unsafe { v3($($a),*) };
                }
            }
            $imp($($a),*)
        }
    };
}
pub(crate) use multiversion;

/// Scratch and outputs of the LayerNorm+ReLU backward.
struct LnBwd<'a> {
    dx: &'a mut [f32],
    dgamma: &'a mut [f32],
    dbeta: &'a mut [f32],
    xhat: &'a mut [f32],
    gxhat: &'a mut [f32],
}

mod kernels {
    //! Row kernels written so that every loop vectorises. A row's reductions
    //! go through 16 independent lanes, element i into lane i mod 16 in order,
    //! then the lanes summed in order and the tail after them (a sequential f32
    //! sum cannot be reordered): every kernel here keeps exactly that order, so
    //! a row's values do not depend on which rows share its batch. The forward
    //! takes the moments of four rows at once (eight independent accumulators
    //! instead of two dependent ones: its reductions were latency-bound).
    use super::LnBwd;

    const L: usize = 16;
    /// Rows whose moments the forward takes together.
    const GROUP: usize = 4;

    /// Σ f(x, j) over each row j of four rows of equal length, in the lanes
    /// as [`sum`] forms it (f the identity: the row sums; x ↦ (x − mean)²:
    /// the squared deviations).
    #[inline(always)]
    fn lanes4(r: [&[f32]; 4], f: impl Fn(f32, usize) -> f32) -> [f32; 4] {
        let mut a = [[0f32; L]; 4];
        let (mut i0, mut i1, mut i2, mut i3) =
            (r[0].chunks_exact(L), r[1].chunks_exact(L), r[2].chunks_exact(L), r[3].chunks_exact(L));
        for (((c0, c1), c2), c3) in (&mut i0).zip(&mut i1).zip(&mut i2).zip(&mut i3) {
            for l in 0..L {
                a[0][l] += f(c0[l], 0);
                a[1][l] += f(c1[l], 1);
                a[2][l] += f(c2[l], 2);
                a[3][l] += f(c3[l], 3);
            }
        }
        let tails = [i0.remainder(), i1.remainder(), i2.remainder(), i3.remainder()];
        std::array::from_fn(|j| a[j].iter().sum::<f32>() + tails[j].iter().map(|&v| f(v, j)).sum::<f32>())
    }

    #[inline(always)]
    fn sum(v: &[f32]) -> f32 {
        let mut acc = [0f32; L];
        let mut it = v.chunks_exact(L);
        for c in &mut it {
            for l in 0..L {
                acc[l] += c[l];
            }
        }
        acc.iter().sum::<f32>() + it.remainder().iter().sum::<f32>()
    }

    #[inline(always)]
    fn dot(a: &[f32], b: &[f32]) -> f32 {
        let mut acc = [0f32; L];
        let (mut ia, mut ib) = (a.chunks_exact(L), b.chunks_exact(L));
        for (ca, cb) in (&mut ia).zip(&mut ib) {
            for l in 0..L {
                acc[l] += ca[l] * cb[l];
            }
        }
        let tail: f32 = ia.remainder().iter().zip(ib.remainder()).map(|(x, y)| x * y).sum();
        acc.iter().sum::<f32>() + tail
    }

    /// Mean and 1/√(var + eps) of a row (biased variance, as `nn.LayerNorm`).
    #[inline(always)]
    fn moments(row: &[f32], eps: f32) -> (f32, f32) {
        let n = row.len() as f32;
        let mean = sum(row) / n;
        let mut acc = [0f32; L];
        let mut it = row.chunks_exact(L);
        for c in &mut it {
            for l in 0..L {
                let d = c[l] - mean;
                acc[l] += d * d;
            }
        }
        let tail: f32 = it.remainder().iter().map(|&v| (v - mean) * (v - mean)).sum();
        let var = (acc.iter().sum::<f32>() + tail) / n;
        (mean, 1.0 / (var + eps).sqrt())
    }

    /// [`moments`] of four rows `x [4, h]` at once: the same values.
    #[inline(always)]
    fn moments4(x: &[f32], h: usize, eps: f32) -> [(f32, f32); 4] {
        let n = h as f32;
        let rows: [&[f32]; 4] = std::array::from_fn(|r| &x[r * h..(r + 1) * h]);
        let mean = lanes4(rows, |x, _| x).map(|s| s / n);
        let sq = lanes4(rows, |x, j| (x - mean[j]) * (x - mean[j]));
        std::array::from_fn(|r| (mean[r], 1.0 / (sq[r] / n + eps).sqrt()))
    }

    super::multiversion!(pub(super) ln_relu_fwd => ln_relu_fwd_imp(
        x: &[f32], gamma: &[f32], beta: &[f32], y: &mut [f32], stats: &mut [f32], h: usize, eps: f32));
    super::multiversion!(pub(super) ln_relu_bwd => ln_relu_bwd_imp(
        x: &[f32], gys: (&[f32], &[f32], &[f32], &[f32]), o: &mut LnBwd<'_>, h: usize, eps: f32, params: bool));

    /// `y = relu((x − mean)·rstd·gamma + beta)` of one row.
    #[inline(always)]
    fn ln_relu_row(xr: &[f32], (mean, rstd): (f32, f32), gamma: &[f32], beta: &[f32], yr: &mut [f32]) {
        for (((y, &x), &g), &b) in yr.iter_mut().zip(xr).zip(gamma).zip(beta) {
            *y = ((x - mean) * rstd * g + b).max(0.0);
        }
    }

    #[inline(always)]
    fn ln_relu_fwd_imp(x: &[f32], gamma: &[f32], beta: &[f32], y: &mut [f32], stats: &mut [f32], h: usize, eps: f32) {
        let keep = !stats.is_empty();
        let rows = x.len() / h;
        let grouped = rows / GROUP * GROUP;
        let mut r = 0;
        while r < rows {
            let mut m = [(0f32, 0f32); GROUP];
            let k = if r < grouped {
                m = moments4(&x[r * h..(r + GROUP) * h], h, eps);
                GROUP
            } else {
                m[0] = moments(&x[r * h..(r + 1) * h], eps);
                1
            };
            for (j, &mj) in m[..k].iter().enumerate() {
                let s = (r + j) * h..(r + j + 1) * h;
                if keep {
                    (stats[2 * (r + j)], stats[2 * (r + j) + 1]) = mj;
                }
                ln_relu_row(&x[s.clone()], mj, gamma, beta, &mut y[s]);
            }
            r += k;
        }
    }

    #[inline(always)]
    fn ln_relu_bwd_imp(
        x: &[f32],
        gys: (&[f32], &[f32], &[f32], &[f32]),
        o: &mut LnBwd<'_>,
        h: usize,
        eps: f32,
        params: bool,
    ) {
        if params {
            ln_relu_bwd_rows::<true>(x, gys, o, h, eps)
        } else {
            ln_relu_bwd_rows::<false>(x, gys, o, h, eps)
        }
    }

    /// The backward's first pass over one row (all slices of length h): x̂ and
    /// ∂/∂x̂ = g·1[y > 0]·γ into `xhat`, `gxhat`; with `P`, dβ += g·1[y > 0]
    /// and dγ += that·x̂ (else they are not touched).
    #[inline(always)]
    fn bwd_first<const P: bool>(
        (xr, gr, yr, gamma): (&[f32], &[f32], &[f32], &[f32]),
        (mean, rstd): (f32, f32),
        xhat: &mut [f32],
        gxhat: &mut [f32],
        dbeta: &mut [f32],
        dgamma: &mut [f32],
    ) {
        let outs = xhat.iter_mut().zip(gxhat.iter_mut()).zip(dbeta.iter_mut()).zip(dgamma.iter_mut());
        let ins = xr.iter().zip(gr).zip(yr).zip(gamma);
        for ((((xh, gx), db), dg), (((&x, &g), &y), &gm)) in outs.zip(ins) {
            let v = (x - mean) * rstd;
            let gy = if y > 0.0 { g } else { 0.0 };
            *xh = v;
            if P {
                *db += gy;
                *dg += gy * v;
            }
            *gx = gy * gm;
        }
    }

    /// The backward row by row (dβ, dγ summed row after row); `P`:
    /// accumulate dgamma, dbeta (else untouched). Four-row reductions here, as
    /// in the forward, and the two reductions in one pass were both measured
    /// slower (under `perf`) and are not kept.
    #[inline(always)]
    fn ln_relu_bwd_rows<const P: bool>(
        x: &[f32],
        (g, y, gamma, stats): (&[f32], &[f32], &[f32], &[f32]),
        o: &mut LnBwd<'_>,
        h: usize,
        eps: f32,
    ) {
        // Every operand cut to length h first: the loops below then carry no
        // bounds checks and vectorise.
        let (xhat, gxhat) = (&mut o.xhat[..h], &mut o.gxhat[..h]);
        let (dgamma, dbeta, gamma) = (&mut o.dgamma[..h], &mut o.dbeta[..h], &gamma[..h]);
        let rows = x.chunks_exact(h).zip(g.chunks_exact(h)).zip(y.chunks_exact(h));
        for (r, (((xr, gr), yr), dxr)) in rows.zip(o.dx.chunks_exact_mut(h)).enumerate() {
            let m = if stats.is_empty() { moments(xr, eps) } else { (stats[2 * r], stats[2 * r + 1]) };
            bwd_first::<P>((xr, gr, yr, gamma), m, xhat, gxhat, dbeta, dgamma);
            let m1 = sum(gxhat) / h as f32;
            let m2 = dot(gxhat, xhat) / h as f32;
            for ((dx, &gx), &xh) in dxr.iter_mut().zip(gxhat.iter()).zip(xhat.iter()) {
                *dx = m.1 * (gx - m1 - xh * m2);
            }
        }
    }
}

/// `relu(LayerNorm(x)·gamma + beta)` over the last dimension, as one node.
pub fn layer_norm_relu(x: &Tensor, gamma: &Tensor, beta: &Tensor, eps: f64, param_grads: bool) -> Result<Tensor> {
    x.contiguous()?.apply_op3(gamma, beta, LayerNormRelu { eps: eps as f32, param_grads })
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    fn rand(n: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-2.0f32..2.0)).collect()
    }

    /// Every row of a batch comes out as it does alone, with the forward's
    /// moments kept or recomputed (width 37: a 16-lane tail).
    #[test]
    fn layer_norm_rows_in_groups_are_bitwise_rows_alone() {
        let (rows, h, eps) = (7, 37, 1e-5);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (x, g, gamma, beta) =
            (rand(rows * h, &mut rng), rand(rows * h, &mut rng), rand(h, &mut rng), rand(h, &mut rng));
        let (mut y, mut stats) = (vec![0f32; rows * h], vec![0f32; 2 * rows]);
        super::ln_relu_fwd(&x, (&gamma, &beta), &mut y, &mut stats, h, eps);
        let scratch = || vec![0f32; h];
        let (mut dx, mut dgamma, mut dbeta) = (vec![0f32; rows * h], vec![0f32; h], vec![0f32; h]);
        let (mut xh, mut gx) = (scratch(), scratch());
        let params = (&mut dgamma[..], &mut dbeta[..], true);
        super::ln_relu_bwd((&x, &g, &y, &gamma, &[]), &mut dx, params, &mut xh, &mut gx, h, eps);
        let mut dx_kept = vec![0f32; rows * h];
        let (mut dg2, mut db2) = (vec![0f32; h], vec![0f32; h]);
        let params = (&mut dg2[..], &mut db2[..], true);
        super::ln_relu_bwd((&x, &g, &y, &gamma, &stats), &mut dx_kept, params, &mut xh, &mut gx, h, eps);
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&dx), bits(&dx_kept), "kept moments = recomputed ones");
        assert_eq!((bits(&dgamma), bits(&dbeta)), (bits(&dg2), bits(&db2)));
        let (mut sum_dg, mut sum_db) = (vec![0f32; h], vec![0f32; h]);
        for r in 0..rows {
            let s = r * h..(r + 1) * h;
            let (mut y1, mut st1) = (vec![0f32; h], vec![0f32; 2]);
            super::ln_relu_fwd(&x[s.clone()], (&gamma, &beta), &mut y1, &mut st1, h, eps);
            assert_eq!(bits(&y1), bits(&y[s.clone()]), "forward row {r}");
            assert_eq!(bits(&st1), bits(&stats[2 * r..2 * r + 2]));
            let (mut dx1, mut dg1, mut db1) = (vec![0f32; h], vec![0f32; h], vec![0f32; h]);
            super::ln_relu_bwd(
                (&x[s.clone()], &g[s.clone()], &y1, &gamma, &[]),
                &mut dx1,
                (&mut dg1, &mut db1, true),
                &mut xh,
                &mut gx,
                h,
                eps,
            );
            assert_eq!(bits(&dx1), bits(&dx[s]), "backward row {r}");
            for i in 0..h {
                sum_dg[i] += dg1[i];
                sum_db[i] += db1[i];
            }
        }
        assert_eq!((bits(&sum_dg), bits(&sum_db)), (bits(&dgamma), bits(&dbeta)), "row-by-row accumulation");
        assert!(y.iter().any(|&v| v == 0.0) && y.iter().any(|&v| v > 0.0), "the ReLU cuts some values");
    }

    /// The kernels as first written, one row at a time, each reduction in its
    /// own pass: 16 lanes, element i into lane i mod 16, lanes summed in order,
    /// then the tail. The four-row forward and the backward must give these bits.
    mod reference {
        const L: usize = 16;

        fn lanes(v: impl Iterator<Item = f32> + Clone, n: usize) -> f32 {
            let full = n / L * L;
            let mut acc = [0f32; L];
            for (i, x) in v.clone().take(full).enumerate() {
                acc[i % L] += x;
            }
            acc.iter().sum::<f32>() + v.skip(full).sum::<f32>()
        }

        pub fn moments(row: &[f32], eps: f32) -> (f32, f32) {
            let n = row.len();
            let mean = lanes(row.iter().copied(), n) / n as f32;
            let var = lanes(row.iter().map(|&v| (v - mean) * (v - mean)), n) / n as f32;
            (mean, 1.0 / (var + eps).sqrt())
        }

        pub fn fwd(x: &[f32], gamma: &[f32], beta: &[f32], h: usize, eps: f32) -> (Vec<f32>, Vec<f32>) {
            let (mut y, mut stats) = (vec![], vec![]);
            for xr in x.chunks_exact(h) {
                let (mean, rstd) = moments(xr, eps);
                stats.extend([mean, rstd]);
                y.extend(xr.iter().zip(gamma).zip(beta).map(|((&x, &g), &b)| ((x - mean) * rstd * g + b).max(0.0)));
            }
            (y, stats)
        }

        /// (dx, dgamma, dbeta).
        pub fn bwd(x: &[f32], g: &[f32], y: &[f32], gamma: &[f32], h: usize, eps: f32) -> [Vec<f32>; 3] {
            let (mut dx, mut dgamma, mut dbeta) = (vec![], vec![0f32; h], vec![0f32; h]);
            for ((xr, gr), yr) in x.chunks_exact(h).zip(g.chunks_exact(h)).zip(y.chunks_exact(h)) {
                let (mean, rstd) = moments(xr, eps);
                let (mut xhat, mut gxhat) = (vec![0f32; h], vec![0f32; h]);
                for i in 0..h {
                    let v = (xr[i] - mean) * rstd;
                    let gy = if yr[i] > 0.0 { gr[i] } else { 0.0 };
                    xhat[i] = v;
                    dbeta[i] += gy;
                    dgamma[i] += gy * v;
                    gxhat[i] = gy * gamma[i];
                }
                let m1 = lanes(gxhat.iter().copied(), h) / h as f32;
                let m2 = lanes(gxhat.iter().zip(&xhat).map(|(a, b)| a * b), h) / h as f32;
                dx.extend((0..h).map(|i| rstd * (gxhat[i] - m1 - xhat[i] * m2)));
            }
            [dx, dgamma, dbeta]
        }
    }

    /// The four-row forward and the backward give the one-row, one-pass
    /// kernels' bits, on widths with and without a tail and batches with and
    /// without a partial group; without `params` the backward leaves dγ, dβ.
    #[test]
    fn layer_norm_kernels_are_bitwise_the_one_row_reference() {
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (rows, h) in [(9, 37), (8, 256), (3, 256), (13, 16), (5, 7)] {
            let eps = 1e-5;
            let (x, g, gamma, beta) =
                (rand(rows * h, &mut rng), rand(rows * h, &mut rng), rand(h, &mut rng), rand(h, &mut rng));
            let (y_ref, stats_ref) = reference::fwd(&x, &gamma, &beta, h, eps);
            let (mut y, mut stats) = (vec![0f32; rows * h], vec![0f32; 2 * rows]);
            super::ln_relu_fwd(&x, (&gamma, &beta), &mut y, &mut stats, h, eps);
            assert_eq!(bits(&y), bits(&y_ref), "forward {rows}x{h}");
            assert_eq!(bits(&stats), bits(&stats_ref), "moments {rows}x{h}");
            let [dx_ref, dg_ref, db_ref] = reference::bwd(&x, &g, &y_ref, &gamma, h, eps);
            let (mut dx, mut dg, mut db) = (vec![0f32; rows * h], vec![7f32; h], vec![7f32; h]);
            let (mut xh, mut gx) = (vec![0f32; h], vec![0f32; h]);
            let params = (&mut dg[..], &mut db[..], true);
            super::ln_relu_bwd((&x, &g, &y, &gamma, &stats), &mut dx, params, &mut xh, &mut gx, h, eps);
            assert_eq!(bits(&dx), bits(&dx_ref), "dx {rows}x{h}");
            assert_eq!((bits(&dg), bits(&db)), (bits(&dg_ref), bits(&db_ref)), "dgamma, dbeta {rows}x{h}");
            let (mut dx2, mut dg2, mut db2) = (vec![0f32; rows * h], vec![7f32; h], vec![7f32; h]);
            super::ln_relu_bwd(
                (&x, &g, &y, &gamma, &[]),
                &mut dx2,
                (&mut dg2, &mut db2, false),
                &mut xh,
                &mut gx,
                h,
                eps,
            );
            assert_eq!(bits(&dx2), bits(&dx_ref), "dx without parameter gradients {rows}x{h}");
            assert!(dg2.iter().chain(&db2).all(|&v| v == 7.0), "a frozen layer's dgamma, dbeta stay as they were");
        }
    }
}
