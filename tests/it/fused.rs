//! The fused kernels equal the primitive-op composition, values and gradients.

use candle_core::{Device, Tensor};
use hammerlab::nets::mlp::{Mlp, MlpConfig};
use hammerlab::nets::{Grad, Params};
use rand::SeedableRng;

struct Net(Mlp);
impl Params for Net {
    fn named_vars(&self) -> Vec<(String, candle_core::Var)> {
        self.0.named_vars("")
    }
}

fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap()
}

#[test]
fn fused_forward_and_backward_match_the_reference() {
    let dev = Device::Cpu;
    for layer_norm in [false, true] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let cfg = MlpConfig { in_dim: 43, hidden: vec![64, 32], out_dim: 3, layer_norm };
        let net = Net(Mlp::new(&cfg, &dev, &mut rng).unwrap());
        // Non-trivial LayerNorm affine and biases so every term of the backward matters.
        for v in net.vars() {
            let noise = hammerlab::nets::dist::standard_normal(v.dims(), &dev, &mut rng).unwrap();
            v.set(&(v.as_tensor() + (noise * 0.3).unwrap()).unwrap()).unwrap();
        }
        let x0 = hammerlab::nets::dist::standard_normal(&[17, 43], &dev, &mut rng).unwrap();
        let x = candle_core::Var::from_tensor(&x0).unwrap();
        let target = hammerlab::nets::dist::standard_normal(&[17, 3], &dev, &mut rng).unwrap();
        let loss = |y: Tensor| (y - &target).unwrap().sqr().unwrap().mean_all().unwrap();
        let yf = net.0.forward(x.as_tensor(), Grad::Track).unwrap();
        let yr = net.0.forward_reference(x.as_tensor(), Grad::Track).unwrap();
        assert!(max_abs_diff(&yf, &yr) < 1e-4, "forward (ln={layer_norm})");
        let (gf, gr) = (loss(yf).backward().unwrap(), loss(yr).backward().unwrap());
        let mut all = net.named_vars();
        all.push(("input".into(), x.clone()));
        for (name, v) in all {
            let (a, b) = (gf.get(v.as_tensor()).unwrap(), gr.get(v.as_tensor()).unwrap());
            let scale = b.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap().max(1e-3);
            let d = max_abs_diff(a, b);
            assert!(d < 1e-4 * scale.max(1.0), "grad {name} (ln={layer_norm}): diff {d}, scale {scale}");
        }
        // Frozen: gradient reaches the input only, and equals the tracked one.
        let gz = loss(net.0.forward(x.as_tensor(), Grad::Frozen).unwrap()).backward().unwrap();
        assert!(net.vars().iter().all(|v| gz.get(v.as_tensor()).is_none()));
        assert!(max_abs_diff(gz.get(x.as_tensor()).unwrap(), gf.get(x.as_tensor()).unwrap()) < 1e-6);
    }
}
