//! Micro-timings of the learner's pieces (ignored; `--ignored --nocapture`).

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::time::Instant;

use candle_core::{Device, Tensor};
use hammerlab::nets::{Adam, AdamConfig, CriticConfig, CriticEnsemble, Grad, Params};
use rand::SeedableRng;

fn time(name: &str, reps: usize, mut f: impl FnMut()) {
    f();
    let t0 = Instant::now();
    for _ in 0..reps {
        f();
    }
    println!("{name:<40} {:9.1} us", t0.elapsed().as_secs_f64() / reps as f64 * 1e6);
}

#[test]
#[ignore]
fn profile_pieces() {
    let dev = Device::Cpu;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let c = CriticEnsemble::new(&CriticConfig { obs_dim: 39, act_dim: 4, hidden: 256, num_critics: 1 }, &dev, &mut rng)
        .unwrap();
    let obs = Tensor::randn(0f32, 1., (256, 39), &dev).unwrap();
    let act = Tensor::randn(0f32, 1., (256, 4), &dev).unwrap();
    let x = CriticEnsemble::input(&obs, &act).unwrap();
    let h = Tensor::randn(0f32, 1., (256, 256), &dev).unwrap();
    let w = Tensor::randn(0f32, 1., (256, 256), &dev).unwrap();
    time("matmul 256x256x256", 200, || {
        h.matmul(&w).unwrap();
    });
    time("matmul t 256x256x256 (h^T h)", 200, || {
        h.t().unwrap().matmul(&h).unwrap();
    });
    time("add 256x256", 200, || {
        (&h + &h).unwrap();
    });
    time("relu 256x256", 200, || {
        h.relu().unwrap();
    });
    time("mean_keepdim 256x256", 200, || {
        h.mean_keepdim(1).unwrap();
    });
    time("broadcast_sub 256x256 - 256x1", 200, || {
        h.broadcast_sub(&h.mean_keepdim(1).unwrap()).unwrap();
    });
    time("broadcast_add 256x256 + 256", 200, || {
        h.broadcast_add(&w.get(0).unwrap()).unwrap();
    });
    time("critic member fwd frozen", 100, || {
        c.forward_member(0, &x, Grad::Frozen).unwrap();
    });
    time("critic member fwd track", 100, || {
        c.forward_member(0, &x, Grad::Track).unwrap();
    });
    time("critic member fwd+bwd", 100, || {
        c.forward_member(0, &x, Grad::Track).unwrap().mean_all().unwrap().backward().unwrap();
    });
    let mut opt = Adam::new(c.vars(), AdamConfig::new(1e-4));
    let g = c.forward_member(0, &x, Grad::Track).unwrap().mean_all().unwrap().backward().unwrap();
    time("adam step (1 critic)", 100, || {
        opt.step(&g).unwrap();
    });

    // candle-nn's AdamW (weight decay 0) on the same parameters.
    let params = candle_nn::ParamsAdamW { lr: 1e-4, weight_decay: 0.0, ..Default::default() };
    let mut adamw = <candle_nn::AdamW as candle_nn::Optimizer>::new(c.vars(), params).unwrap();
    time("candle-nn AdamW step (1 critic)", 100, || {
        candle_nn::Optimizer::step(&mut adamw, &g).unwrap();
    });
    // Ensemble of 10 as one batched [N, in, out] layer vs 10 separate layers
    // (primitive candle matmul + bias, hidden 256, batch 256).
    let n = 10;
    let xs = Tensor::randn(0f32, 1., (n, 256, 256), &dev).unwrap();
    let ws = Tensor::randn(0f32, 1., (n, 256, 256), &dev).unwrap();
    let bs = Tensor::randn(0f32, 1., (n, 1, 256), &dev).unwrap();
    time("batched [10,256,256] matmul+bias", 50, || {
        xs.matmul(&ws).unwrap().broadcast_add(&bs).unwrap();
    });
    let xv: Vec<Tensor> = (0..n).map(|i| xs.get(i).unwrap()).collect();
    let wv: Vec<Tensor> = (0..n).map(|i| ws.get(i).unwrap()).collect();
    let bv: Vec<Tensor> = (0..n).map(|i| bs.get(i).unwrap().squeeze(0).unwrap()).collect();
    time("10 separate matmul+bias", 50, || {
        for i in 0..n {
            xv[i].matmul(&wv[i]).unwrap().broadcast_add(&bv[i]).unwrap();
        }
    });
    time("10 separate fused linear", 50, || {
        for i in 0..n {
            hammerlab::nets::fused::linear(&xv[i], &wv[i], &bv[i], false, true).unwrap();
        }
    });
}
