//! Replay n-step windows (DrQ-v2 replay), GAE and PPO clip-loss vectors (the
//! CS224R HW2 2026 Problem 2 GAE and clipped surrogate).

use candle_core::{Device, Tensor};
use hammerlab::buffers::replay::ReplayState;
use hammerlab::buffers::{compute_gae, compute_gae_split, ppo_clip_loss, ReplayBuffer, ReplayConfig};
use hammerlab::snapshot::Resumable;

fn buffer(nstep: usize, capacity: usize) -> ReplayBuffer {
    ReplayBuffer::new(ReplayConfig { obs_dim: 2, act_dim: 1, capacity, nstep, gamma: 0.9, seed: 0 })
}

/// Episode of T = 5 transitions, obs o_t = [t, −t], a_t = [10 t], r_t = t + 1.
fn add_episode(rb: &mut ReplayBuffer, offset: f32, disc: &[f32]) {
    let t = disc.len();
    let obs: Vec<[f32; 2]> = (0..=t).map(|i| [offset + i as f32, -(offset + i as f32)]).collect();
    let act: Vec<[f32; 1]> = (0..t).map(|i| [10.0 * i as f32]).collect();
    let rew: Vec<f32> = (0..t).map(|i| i as f32 + 1.0).collect();
    rb.add_episode(&obs, &act, &rew, disc).unwrap();
}

#[test]
fn nstep_windows_and_truncation_at_episode_end() {
    let mut rb = buffer(3, 1000);
    add_episode(&mut rb, 0.0, &[1.0; 5]);
    let g = 0.9f32;
    // Full window from t = 1: r = 2 + .9·3 + .81·4, discount γ³, next obs o_4.
    let w = rb.window(0, 1);
    assert_eq!(w.obs, vec![1.0, -1.0]);
    assert_eq!(w.act, vec![10.0]);
    assert!((w.rew - (2.0 + g * 3.0 + g * g * 4.0)).abs() < 1e-5);
    assert!((w.discount - g.powi(3)).abs() < 1e-6);
    assert_eq!(w.next_obs, vec![4.0, -4.0]);
    // t = 3: only 2 steps remain: r = 4 + .9·5, discount γ², next obs o_5 (the last one).
    let w = rb.window(0, 3);
    assert!((w.rew - (4.0 + g * 5.0)).abs() < 1e-5);
    assert!((w.discount - g * g).abs() < 1e-6);
    assert_eq!(w.next_obs, vec![5.0, -5.0]);
    // t = 4: one step, discount γ: the time limit still bootstraps.
    let w = rb.window(0, 4);
    assert!((w.rew - 5.0).abs() < 1e-6 && (w.discount - g).abs() < 1e-6);
    assert_eq!(w.next_obs, vec![5.0, -5.0]);
}

#[test]
fn nstep_respects_terminal_discounts() {
    let mut rb = buffer(3, 1000);
    add_episode(&mut rb, 0.0, &[1.0, 0.0, 1.0, 1.0, 1.0]);
    // From t = 0: r0 + γ r1, then d1 = 0 kills the rest and the bootstrap.
    let w = rb.window(0, 0);
    assert!((w.rew - (1.0 + 0.9 * 2.0)).abs() < 1e-6);
    assert_eq!(w.discount, 0.0);
}

#[test]
fn sampling_never_crosses_episodes_and_evicts_whole_episodes() {
    let mut rb = buffer(3, 12);
    add_episode(&mut rb, 0.0, &[1.0; 5]);
    add_episode(&mut rb, 100.0, &[1.0; 5]);
    assert_eq!(rb.len(), 10);
    let b = rb.sample(512, &Device::Cpu).unwrap();
    let obs = b.obs.to_vec2::<f32>().unwrap();
    let next = b.next_obs.to_vec2::<f32>().unwrap();
    for (o, n) in obs.iter().zip(&next) {
        assert_eq!((o[0] >= 100.0), (n[0] >= 100.0), "window crossed an episode");
        let k = n[0] - o[0];
        assert!((1.0..=3.0).contains(&k));
    }
    assert!(obs.iter().any(|o| o[0] >= 100.0) && obs.iter().any(|o| o[0] < 100.0));
    // A third episode exceeds capacity 12: the oldest whole episode goes.
    add_episode(&mut rb, 200.0, &[1.0; 5]);
    assert_eq!((rb.len(), rb.num_episodes()), (10, 2));
    assert_eq!(rb.window(0, 0).obs, vec![100.0, -100.0]);
}

#[test]
fn online_push_commits_at_episode_end() {
    let mut rb = buffer(2, 100);
    rb.start_episode(&[0.0, 0.0]).unwrap();
    rb.push(&[1.0], 1.0, 1.0, &[1.0, 1.0], false).unwrap();
    assert!(rb.is_empty(), "unfinished episodes are not sampled");
    rb.push(&[2.0], 2.0, 1.0, &[2.0, 2.0], true).unwrap();
    assert_eq!(rb.len(), 2);
    let w = rb.window(0, 0);
    assert!((w.rew - (1.0 + 0.9 * 2.0)).abs() < 1e-6);
    assert_eq!(w.next_obs, vec![2.0, 2.0]);
    assert!(rb.add_episode(&[[0.0f32; 2]], &[[0.0f32; 1]], &[0.0], &[1.0]).is_err(), "obs must have T+1 rows");
}

#[test]
fn replay_state_round_trips_through_a_resume_snapshot() {
    // Capacity 11: the third episode evicts the first, so `first` is not 0.
    let mut a = buffer(3, 11);
    add_episode(&mut a, 0.0, &[1.0; 5]);
    add_episode(&mut a, 100.0, &[1.0, 1.0, 0.0, 1.0, 1.0]);
    add_episode(&mut a, 200.0, &[1.0; 5]);
    a.start_episode(&[7.0, 7.0]).unwrap();
    a.push(&[3.0], 0.5, 1.0, &[8.0, 8.0], false).unwrap();
    a.sample(4, &Device::Cpu).unwrap(); // move the RNG on
    let mut st = hammerlab::snapshot::State::new();
    a.save_state(&mut st, "replay").unwrap();
    let rs: ReplayState = st.meta("replay").unwrap();
    assert_eq!((rs.lengths.clone(), rs.pending, rs.first), (vec![5, 5, 1], true, 5));
    let path = std::env::temp_dir().join(format!("hl-replay-state-{}.safetensors", std::process::id()));
    st.save(&path).unwrap();
    let st = hammerlab::snapshot::State::load(&path).unwrap().unwrap();
    let _ = std::fs::remove_file(&path);
    let mut b = buffer(3, 11);
    b.load_state(&st, "replay").unwrap();
    assert_eq!((b.len(), b.num_episodes()), (a.len(), a.num_episodes()));
    for r in [&mut a, &mut b] {
        // Finishing the unfinished episode evicts the oldest in both.
        r.push(&[4.0], 1.5, 1.0, &[9.0, 9.0], true).unwrap();
    }
    assert_eq!((a.len(), a.num_episodes()), (7, 2));
    assert_eq!((b.len(), b.num_episodes()), (a.len(), a.num_episodes()));
    for e in 0..a.num_episodes() {
        assert_eq!(a.window(e, 0), b.window(e, 0));
    }
    let (x, y) = (a.sample(64, &Device::Cpu).unwrap(), b.sample(64, &Device::Cpu).unwrap());
    for (p, q) in [(&x.obs, &y.obs), (&x.act, &y.act), (&x.rew, &y.rew), (&x.next_obs, &y.next_obs)] {
        assert_eq!(
            p.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            q.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        );
    }
}

#[test]
fn gae_matches_the_handout_vector() {
    let (adv, ret) = compute_gae(
        &[1.2, -0.3, 0.5, 2.0],
        &[0.4, -0.1, 0.2, 0.8],
        &[-0.1, 0.2, 0.8, -0.4],
        &[0.0, 1.0, 0.0, 0.0],
        0.99,
        0.95,
    );
    let (wa, wr) = ([0.5129f32, -0.2, 1.848162, 0.804], [0.9129f32, -0.3, 2.048162, 1.604]);
    for i in 0..4 {
        assert!((adv[i] - wa[i]).abs() < 1e-5, "A[{i}] = {} vs {}", adv[i], wa[i]);
        assert!((ret[i] - wr[i]).abs() < 1e-5, "R[{i}] = {} vs {}", ret[i], wr[i]);
    }
    // Split form, time limit at t = 1 instead of a terminal: δ_1 bootstraps, recursion still cut.
    let (adv2, _) = compute_gae_split(
        &[1.2, -0.3, 0.5, 2.0],
        &[0.4, -0.1, 0.2, 0.8],
        &[-0.1, 0.2, 0.8, -0.4],
        &[0.0; 4],
        &[0.0, 1.0, 0.0, 0.0],
        0.99,
        0.95,
    );
    assert!((adv2[1] - (-0.3 + 0.99 * 0.2 + 0.1)).abs() < 1e-6);
    assert!((adv2[2] - adv[2]).abs() < 1e-6 && (adv2[3] - adv[3]).abs() < 1e-6);
}

#[test]
fn clip_loss_matches_the_handout_vector() {
    let dev = Device::Cpu;
    let ratio = Tensor::new(&[1.5f32, 0.7, 1.1], &dev).unwrap();
    let adv = Tensor::new(&[1.0f32, 1.0, -1.0], &dev).unwrap();
    let l = ppo_clip_loss(&ratio, &adv, 0.2).unwrap().to_scalar::<f32>().unwrap();
    assert!((l - -0.266_666_68).abs() < 1e-6, "{l}");
}

#[test]
fn rollout_buffer_gae_spans_episodes_and_minibatches_cover_it() {
    use hammerlab::buffers::{RolloutBuffer, RolloutStep};
    use rand::SeedableRng;
    let mut rb = RolloutBuffer::new(2, 1, 4);
    let (r, v, nv) = ([1.2f32, -0.3, 0.5, 2.0], [0.4f32, -0.1, 0.2, 0.8], [-0.1f32, 0.2, 0.8, -0.4]);
    for t in 0..4 {
        rb.push(RolloutStep {
            obs: &[t as f32, 0.0],
            act: &[t as f32],
            log_prob: -1.0,
            rew: r[t],
            value: v[t],
            next_value: nv[t],
            terminal: t == 1,
            episode_end: t == 1,
        })
        .unwrap();
    }
    assert!(rb.is_full());
    let adv = rb.finish(0.99, 0.95).to_vec();
    // The handout vector: its last step has no successor either.
    let want = [0.5129f32, -0.2, 1.848162, 0.804];
    for i in 0..4 {
        assert!((adv[i] - want[i]).abs() < 1e-5);
    }
    rb.normalize_advantages();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mbs = rb.minibatches(3, &mut rng, &Device::Cpu).unwrap();
    assert_eq!(mbs.iter().map(|b| b.obs.dim(0).unwrap()).collect::<Vec<_>>(), vec![3, 1]);
    let mut seen: Vec<f32> = mbs.iter().flat_map(|b| b.act.flatten_all().unwrap().to_vec1::<f32>().unwrap()).collect();
    seen.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(seen, vec![0.0, 1.0, 2.0, 3.0]);
    let a: Vec<f32> = mbs.iter().flat_map(|b| b.adv.flatten_all().unwrap().to_vec1::<f32>().unwrap()).collect();
    let mean = a.iter().sum::<f32>() / 4.0;
    let var = a.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / 3.0;
    assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-4);
    assert!(rb
        .push(RolloutStep {
            obs: &[0.0, 0.0],
            act: &[0.0],
            log_prob: 0.0,
            rew: 0.0,
            value: 0.0,
            next_value: 0.0,
            terminal: false,
            episode_end: false
        })
        .is_err());
}

/// With several action numbers and an observation of another length, each
/// window and each sampled row pairs o_t with a_t (rows sliced at t·dim).
#[test]
fn windows_and_samples_pair_each_observation_with_its_own_action() {
    let mut rb = ReplayBuffer::new(ReplayConfig { obs_dim: 2, act_dim: 3, capacity: 100, nstep: 1, gamma: 0.9, seed: 4 });
    let t = 6;
    let obs: Vec<[f32; 2]> = (0..=t).map(|i| [i as f32, 100.0 + i as f32]).collect();
    let act: Vec<[f32; 3]> = (0..t).map(|i| [10.0 * i as f32, 10.0 * i as f32 + 1.0, 10.0 * i as f32 + 2.0]).collect();
    rb.add_episode(&obs, &act, &vec![0.0; t], &vec![1.0; t]).unwrap();
    for i in 0..t {
        let w = rb.window(0, i);
        assert_eq!((w.obs, w.act), (obs[i].to_vec(), act[i].to_vec()), "window {i}");
        assert_eq!(w.next_obs, obs[i + 1].to_vec());
    }
    let b = rb.sample(64, &Device::Cpu).unwrap();
    let (o, a) = (b.obs.to_vec2::<f32>().unwrap(), b.act.to_vec2::<f32>().unwrap());
    for (o, a) in o.iter().zip(&a) {
        let i = o[0] as usize;
        assert_eq!((o.as_slice(), a.as_slice()), (&obs[i][..], &act[i][..]), "a sampled row");
    }
}
