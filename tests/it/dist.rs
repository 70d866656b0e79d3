//! TruncatedNormal: closed forms, clamp bounds, straight-through gradient.

use candle_core::{Device, Tensor, Var};
use hammerlab::nets::{Std, TruncatedNormal};
use rand::SeedableRng;

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

#[test]
fn log_prob_and_entropy_match_closed_forms() {
    let dev = Device::Cpu;
    let mu = [0.3f32, -0.5, 0.9, 0.0];
    let x = [0.1f32, -0.2, 1.5, -0.7];
    let mean = Tensor::new(&[mu], &dev).unwrap();
    let value = Tensor::new(&[x], &dev).unwrap();
    for sigma in [0.1f64, 0.5, 1.3] {
        let d = TruncatedNormal::new(mean.clone(), Std::Fixed(sigma));
        let lp: Vec<f32> = d.log_prob(&value).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let h: Vec<f32> = d.entropy().unwrap().flatten_all().unwrap().to_vec1().unwrap();
        // Same numbers through the tensor-σ path.
        let st = Tensor::full(sigma as f32, (1, 4), &dev).unwrap();
        let dt = TruncatedNormal::new(mean.clone(), Std::Tensor(st));
        let lpt: Vec<f32> = dt.log_prob(&value).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let ht: Vec<f32> = dt.entropy().unwrap().flatten_all().unwrap().to_vec1().unwrap();
        for i in 0..4 {
            let z = (x[i] as f64 - mu[i] as f64) / sigma;
            let want = -0.5 * z * z - sigma.ln() - HALF_LN_2PI;
            assert!((lp[i] as f64 - want).abs() < 1e-4, "log_prob σ={sigma}: {} vs {want}", lp[i]);
            assert!((lpt[i] as f64 - want).abs() < 1e-4, "tensor log_prob σ={sigma}");
            let hw = 0.5 + HALF_LN_2PI + sigma.ln();
            assert!((h[i] as f64 - hw).abs() < 1e-5 && (ht[i] as f64 - hw).abs() < 1e-5);
        }
    }
}

#[test]
fn samples_are_clamped_and_noise_is_clipped() {
    let dev = Device::Cpu;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    // Means at and beyond the box edges, large σ.
    let mean = Tensor::new(&[[0.99f32, -0.99, 0.0, 0.5]], &dev).unwrap().repeat((512, 1)).unwrap();
    let d = TruncatedNormal::new(mean.clone(), Std::Fixed(2.0));
    let s: Vec<f32> = d.sample(None, &mut rng).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let (lo, hi) = ((-1.0f64 + 1e-6) as f32, (1.0f64 - 1e-6) as f32);
    assert!(s.iter().all(|&v| (lo..=hi).contains(&v)), "sample outside [−1+1e-6, 1−1e-6]");
    assert!(s.iter().all(|&v| v.abs() < 1.0), "sample outside (-1, 1)");
    assert!(s.iter().any(|&v| v > 0.999_99), "large σ should hit the upper clamp");
    // With clip 0.3 the noise about a central mean stays within ±0.3.
    let d = TruncatedNormal::new(Tensor::zeros((512, 4), candle_core::DType::F32, &dev).unwrap(), Std::Fixed(2.0));
    let s: Vec<f32> = d.sample(Some(0.3), &mut rng).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert!(s.iter().all(|&v| v.abs() <= 0.3 + 1e-6));
    assert!(s.iter().any(|&v| (v.abs() - 0.3).abs() < 1e-6), "clip should bind at σ = 2");
}

/// A sample is μ + clip(σ·ε, ±c) for the seeded standard Normal draws ε
/// (then the box clamp): the same numbers, element by element, for a fixed σ
/// and a per-dimension σ tensor; and over many draws its mean is μ and its
/// spread σ (a sample that scaled ε wrongly, dropped the clip's lower bound or
/// subtracted the noise would fail one of these).
#[test]
fn a_sample_is_the_mean_plus_the_clipped_scaled_seeded_noise() {
    use hammerlab::nets::dist::standard_normal;
    let dev = Device::Cpu;
    let mu = [0.1f32, -0.4, 0.3, 0.0];
    let sig = [0.2f32, 0.05, 0.15, 0.3];
    let mean = Tensor::new(&[mu], &dev).unwrap().repeat((256, 1)).unwrap();
    for (clip, tensor_std) in [(None, false), (Some(0.25), false), (None, true), (Some(0.25), true)] {
        let std = if tensor_std { Std::Tensor(Tensor::new(&[sig], &dev).unwrap()) } else { Std::Fixed(0.2) };
        let d = TruncatedNormal::new(mean.clone(), std);
        let s: Vec<f32> = d
            .sample(clip, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5))
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let eps: Vec<f32> =
            standard_normal(&[256, 4], &dev, &mut rng).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let mut clipped = 0;
        for (k, (&v, &e)) in s.iter().zip(&eps).enumerate() {
            let sd = if tensor_std { sig[k % 4] } else { 0.2 };
            let mut noise = e * sd;
            if let Some(c) = clip {
                clipped += usize::from(noise.abs() > c as f32);
                noise = noise.clamp(-c as f32, c as f32);
            }
            let want = (mu[k % 4] + noise).clamp((-1.0f64 + 1e-6) as f32, (1.0f64 - 1e-6) as f32);
            assert!((v - want).abs() < 1e-6, "clip {clip:?}, tensor σ {tensor_std}, element {k}: {v} vs {want}");
        }
        if clip.is_some() {
            assert!(clipped > 10, "the clip binds on both sides at σ ≥ 0.2 (clipped {clipped})");
        }
    }
    // Mean and spread over many draws, per dimension.
    let n = 20_000;
    let mean = Tensor::new(&[mu], &dev).unwrap().repeat((n, 1)).unwrap();
    let d = TruncatedNormal::new(mean, Std::Tensor(Tensor::new(&[sig], &dev).unwrap()));
    let s = d.sample(None, &mut rand_chacha::ChaCha8Rng::seed_from_u64(6)).unwrap().to_vec2::<f32>().unwrap();
    for j in 0..4 {
        let m = s.iter().map(|r| r[j] as f64).sum::<f64>() / n as f64;
        let sd = (s.iter().map(|r| (r[j] as f64 - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((m - mu[j] as f64).abs() < 4.0 * sig[j] as f64 / (n as f64).sqrt(), "dim {j}: mean {m}");
        assert!((sd / sig[j] as f64 - 1.0).abs() < 0.05, "dim {j}: spread {sd} for σ {}", sig[j]);
    }
}

#[test]
fn sample_gradient_is_straight_through() {
    let dev = Device::Cpu;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // Means far outside the box: every sample is clamped, the gradient must still be 1.
    let mean = Var::new(&[[3.0f32, -3.0, 0.2, 0.95]], &dev).unwrap();
    let d = TruncatedNormal::new(mean.as_tensor().clone(), Std::Fixed(0.1));
    let s = d.sample(None, &mut rng).unwrap();
    let v: Vec<f32> = s.flatten_all().unwrap().to_vec1().unwrap();
    assert!((v[0] as f64 - (1.0 - 1e-6)).abs() < 1e-6 && (v[1] as f64 + (1.0 - 1e-6)).abs() < 1e-6);
    let g = s.sum_all().unwrap().backward().unwrap();
    let gm: Vec<f32> = g.get(mean.as_tensor()).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert_eq!(gm, vec![1.0; 4]);
}

#[test]
fn mean_is_the_untruncated_mean() {
    let dev = Device::Cpu;
    let m = Tensor::new(&[[0.25f32, -0.75]], &dev).unwrap();
    let d = TruncatedNormal::new(m.clone(), Std::Fixed(0.3));
    assert_eq!(d.mean().to_vec2::<f32>().unwrap(), m.to_vec2::<f32>().unwrap());
}

/// The analytic KL between two diagonal Normals: 0 for one and the same, the
/// closed form otherwise, equal to a Monte-Carlo estimate of E_p[ln p − ln q],
/// and finite with a reference σ of 1e-5 where the sampled estimate is huge.
#[test]
fn kl_normal_matches_its_closed_form_and_a_monte_carlo_estimate() {
    use hammerlab::nets::dist::kl_normal;
    let dev = Device::Cpu;
    let mp = Tensor::new(&[[0.2f32, -0.4]], &dev).unwrap();
    let mq = Tensor::new(&[[0.0f32, -0.1]], &dev).unwrap();
    let sp = Tensor::new(&[[0.3f32, 0.05]], &dev).unwrap();
    let p = TruncatedNormal::new(mp.clone(), Std::Tensor(sp.clone()));
    let q = TruncatedNormal::new(mq.clone(), Std::Fixed(0.2));
    let kl: Vec<f32> = kl_normal(&p, &q).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let same: Vec<f32> = kl_normal(&p, &p).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert!(same.iter().all(|v| v.abs() < 1e-6), "{same:?}");
    let (m1, m2, s1, s2) = ([0.2f64, -0.4], [0.0f64, -0.1], [0.3f64, 0.05], 0.2f64);
    for i in 0..2 {
        let want = (s2 / s1[i]).ln() + (s1[i] * s1[i] + (m1[i] - m2[i]).powi(2)) / (2.0 * s2 * s2) - 0.5;
        assert!((kl[i] as f64 - want).abs() < 1e-5, "dim {i}: {} vs {want}", kl[i]);
    }
    // Monte Carlo with 200k draws of the untruncated p (no clamp: σ small enough).
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let n = 200_000;
    let big_p = TruncatedNormal::new(mp.broadcast_as((n, 2)).unwrap().contiguous().unwrap(), Std::Tensor(sp.clone()));
    let big_q = TruncatedNormal::new(mq.broadcast_as((n, 2)).unwrap().contiguous().unwrap(), Std::Fixed(0.2));
    let x = big_p.sample(None, &mut rng).unwrap();
    let est: Vec<f32> =
        (big_p.log_prob(&x).unwrap() - big_q.log_prob(&x).unwrap()).unwrap().mean(0).unwrap().to_vec1().unwrap();
    for i in 0..2 {
        assert!((est[i] - kl[i]).abs() < 0.02 * kl[i].max(0.1), "dim {i}: MC {} vs {}", est[i], kl[i]);
    }
    // A near-deterministic reference (the course's σ floor): finite, as the closed form says.
    let tiny = TruncatedNormal::new(mq, Std::Fixed(1e-5));
    let kl: Vec<f32> = kl_normal(&p, &tiny).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert!(kl.iter().all(|v| v.is_finite() && *v > 1e6), "{kl:?}");
}
