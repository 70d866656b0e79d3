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

/// The hand-differentiated pass (`nets::tape`) gives bitwise the graph's
/// output, parameter gradients and input gradient, for every layout of
/// network, with one tape reused across networks and batch sizes.
#[test]
fn taped_pass_is_bitwise_the_graph_one() {
    use hammerlab::nets::tape::{Tape, Want};
    let dev = Device::Cpu;
    let bits =
        |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let slice_bits = |v: &[f32]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let mut tape = Tape::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let layouts = [(vec![64, 32], true), (vec![40, 6], false), (vec![], false), (vec![24], true)];
    for (hidden, layer_norm) in layouts {
        let cfg = MlpConfig { in_dim: 11, hidden, out_dim: 3, layer_norm };
        let net = Net(Mlp::new(&cfg, &dev, &mut rng).unwrap());
        for v in net.vars() {
            let noise = hammerlab::nets::dist::standard_normal(v.dims(), &dev, &mut rng).unwrap();
            v.set(&(v.as_tensor() + (noise * 0.3).unwrap()).unwrap()).unwrap();
        }
        for bsz in [17, 3, 40] {
            let x = hammerlab::nets::dist::standard_normal(&[bsz, 11], &dev, &mut rng).unwrap();
            let dout = hammerlab::nets::dist::standard_normal(&[bsz, 3], &dev, &mut rng).unwrap();
            let (xs, ds) = (
                x.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                dout.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            );
            // Parameters: the graph's gradient of Σ y ⊙ dout is dout at y.
            let y = net.0.forward(&x, Grad::Track).unwrap();
            let grads = (&y * &dout).unwrap().sum_all().unwrap().backward().unwrap();
            let yt = net.0.forward_taped(&xs, bsz, &mut tape).unwrap().to_vec();
            assert_eq!(slice_bits(&yt), bits(&y), "forward, {cfg:?}, batch {bsz}");
            net.0.backward_taped(&xs, &ds, &mut tape, Want::Params).unwrap();
            for (i, v) in net.vars().iter().enumerate() {
                let g = grads.get(v.as_tensor()).expect("every parameter has a gradient");
                assert_eq!(slice_bits(&tape.grads[i]), bits(g), "parameter {i}, {cfg:?}, batch {bsz}");
            }
            // The input, through the frozen network.
            let xv = candle_core::Var::from_tensor(&x).unwrap();
            let y = net.0.forward(xv.as_tensor(), Grad::Frozen).unwrap();
            let grads = (&y * &dout).unwrap().sum_all().unwrap().backward().unwrap();
            net.0.forward_taped(&xs, bsz, &mut tape).unwrap();
            let dx = net.0.backward_taped(&xs, &ds, &mut tape, Want::Input).unwrap().to_vec();
            assert_eq!(
                slice_bits(&dx),
                bits(grads.get(xv.as_tensor()).unwrap()),
                "input gradient, {cfg:?}, batch {bsz}"
            );
        }
    }
    // A tape holds one network's pass: another network's backward on it is refused.
    let cfg = MlpConfig { in_dim: 11, hidden: vec![8], out_dim: 3, layer_norm: true };
    let (a, b) = (Mlp::new(&cfg, &dev, &mut rng).unwrap(), Mlp::new(&cfg, &dev, &mut rng).unwrap());
    let (xs, ds) = (vec![0.5f32; 2 * 11], vec![1f32; 2 * 3]);
    a.forward_taped(&xs, 2, &mut tape).unwrap();
    let err = b.backward_taped(&xs, &ds, &mut tape, Want::Params).unwrap_err().to_string();
    assert!(err.contains("no forward pass of this network"), "{err}");
    let err = a.backward_taped(&xs[..11], &ds, &mut tape, Want::Params).unwrap_err().to_string();
    assert!(err.contains("input of 11"), "{err}");
    assert!(a.forward_taped(&[], 0, &mut tape).unwrap_err().to_string().contains("empty batch"));
}
