//! The DQN's pieces one by one (`src/algos/dqn.rs`): what the replay stores at a
//! time limit and the TD target it gives, the ε schedule, the target network's
//! update, and evaluation that leaves the training run as it is.

use crate::common::{bin, tmp};
use candle_core::{Device, Tensor};
use hammerlab::algos::dqn::{argmax_ties, epsilon, Agent, DqnBatch, DqnConfig, Replay};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use hammerlab::config::compose;
use hammerlab::envs::gridworlds::GridEnv;
use hammerlab::nets::Grad;
use std::path::Path;

fn dqn_config(overrides: &[&str]) -> DqnConfig {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs"), "dqn", &o).unwrap().typed().unwrap()
}

fn vals(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

fn params(agent_net: &hammerlab::nets::mlp::Mlp) -> Vec<f32> {
    agent_net.vars().iter().flat_map(|v| vals(v.as_tensor())).collect()
}

#[test]
fn a_time_limit_bootstraps_and_only_termination_cuts_the_target() {
    for double in [false, true] {
        let flag = format!("double_dqn={double}");
        let cfg =
            dqn_config(&["env=gridworld_apple", "env.size=4", "env.max_steps=5", "hidden_dim=16", "gamma=0.9", &flag]);
        let mut agent = Agent::new(&cfg).unwrap();
        // Episode 1 ends on the time limit; episode 2 places the slices (terminates).
        let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, 3);
        let mut steps = Vec::new();
        let mut o = env.reset();
        for a in [1, 3, 4, 0, 2] {
            let s = env.step(a).unwrap();
            steps.push((o.clone(), a, s.clone()));
            o = s.obs;
        }
        assert!(steps[4].2.truncated && !steps[4].2.terminated);
        let mut o = env.reset();
        let GridEnv::Apple(w) = &mut env else { unreachable!() };
        (w.apple, w.plate) = ((1, 0), (2, 0));
        for a in [1, 4, 4, 1, 4] {
            let s = env.step(a).unwrap();
            steps.push((o.clone(), a, s.clone()));
            o = s.obs;
        }
        assert!(steps[9].2.terminated && !steps[9].2.truncated);
        // Each transition through the replay, one at a time (a buffer of one holds just it).
        let rows: Vec<DqnBatch> = steps
            .iter()
            .map(|(obs, a, s)| {
                let mut r = Replay::new(obs.len(), 1, 7);
                r.push_step(obs, *a, s);
                r.sample(1, &Device::Cpu).unwrap()
            })
            .collect();
        let cat = |f: fn(&DqnBatch) -> &Tensor| Tensor::cat(&rows.iter().map(f).collect::<Vec<_>>(), 0).unwrap();
        let batch = DqnBatch {
            obs: cat(|b| &b.obs),
            act: cat(|b| &b.act),
            rew: cat(|b| &b.rew),
            next_obs: cat(|b| &b.next_obs),
            terminal: cat(|b| &b.terminal),
        };
        let terminal = vals(&batch.terminal);
        let want: Vec<f32> = steps.iter().map(|(_, _, s)| f32::from(u8::from(s.terminated))).collect();
        assert_eq!(terminal, want, "the replay marks terminal = terminated, never a truncation");
        // The online net moves away from the target so a* matters.
        for _ in 0..20 {
            agent.update(&batch).unwrap();
        }
        let y = vals(&agent.td_target(&batch).unwrap());
        let qn: Vec<Vec<f32>> = agent.q.forward(&batch.next_obs, Grad::Frozen).unwrap().to_vec2().unwrap();
        let qt: Vec<Vec<f32>> = agent.target.forward(&batch.next_obs, Grad::Frozen).unwrap().to_vec2().unwrap();
        let argmax = |v: &Vec<f32>| (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        for (k, (_, _, s)) in steps.iter().enumerate() {
            let r = s.reward as f32;
            let a_star = if double { argmax(&qn[k]) } else { argmax(&qt[k]) };
            let want = if s.terminated { r } else { r + 0.9 * qt[k][a_star] };
            assert!((y[k] - want).abs() < 1e-5, "double={double} step {k}: y {} vs {want}", y[k]);
        }
        let boot = 0.9 * qt[4][if double { argmax(&qn[4]) } else { argmax(&qt[4]) }];
        assert!(boot.abs() > 1e-4, "the time-limit row's bootstrap term is not ~0 ({boot})");
    }
}

#[test]
fn epsilon_is_linear_then_flat() {
    let cfg = dqn_config(&["epsilon_start=1.0", "epsilon_end=0.05", "epsilon_decay_steps=20000"]);
    let close = |t: u64, want: f64| {
        let e = epsilon(&cfg, t);
        assert!((e - want).abs() < 1e-12, "ε({t}) = {e}, want {want}");
    };
    close(0, 1.0);
    close(1, 1.0 - 0.95 / 20000.0);
    close(5000, 1.0 - 0.95 * 0.25);
    close(10000, 0.525);
    close(19999, 0.05 + 0.95 / 20000.0);
    close(20000, 0.05);
    close(20001, 0.05);
    close(1_000_000, 0.05);
    let flat = dqn_config(&["epsilon_decay_steps=0", "epsilon_end=0.1"]);
    for t in [0, 7] {
        assert!(
            (epsilon(&flat, t) - 0.1).abs() < 1e-12,
            "no decay: ε_end from the start, ε({t}) = {}",
            epsilon(&flat, t)
        );
    }
}

#[test]
fn the_target_network_moves_by_tau_every_target_update_every_steps() {
    for tau in [0.25, 1.0] {
        let (every, t) = ("target_update_every=3".to_string(), format!("target_tau={tau}"));
        let cfg = dqn_config(&["env.size=4", "hidden_dim=8", &every, &t]);
        let mut agent = Agent::new(&cfg).unwrap();
        let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, 5);
        let mut r = Replay::new(cfg.env.dims().0, 16, 1);
        let mut o = env.reset();
        for a in [1, 3, 1, 3, 0, 2] {
            let s = env.step(a).unwrap();
            r.push_step(&o, a, &s);
            o = s.obs;
        }
        let batch = r.sample(6, &Device::Cpu).unwrap();
        let before = params(&agent.target);
        for steps_done in [1, 2] {
            agent.update(&batch).unwrap();
            assert!(!agent.sync_target(steps_done).unwrap());
            assert_eq!(params(&agent.target), before, "τ={tau}: no update after {steps_done} steps");
        }
        agent.update(&batch).unwrap();
        let online = params(&agent.q);
        assert!(online.iter().zip(&before).any(|(a, b)| (a - b).abs() > 1e-4), "the online net moved");
        assert!(agent.sync_target(3).unwrap());
        for ((now, was), on) in params(&agent.target).iter().zip(&before).zip(&online) {
            let want = tau as f32 * on + (1.0 - tau as f32) * was;
            assert!((now - want).abs() < 1e-6, "τ={tau}: θ̄ {now} vs τθ + (1 − τ)θ̄ = {want}");
        }
    }
}

/// A CSV without the wall-clock columns.
fn without_time(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| !header[i].ends_with("_time")).collect();
    let row = |l: &str| {
        let f: Vec<&str> = l.split(',').collect();
        keep.iter().map(|&i| f[i].to_string()).collect::<Vec<_>>()
    };
    std::iter::once(row(&header.join(","))).chain(lines.map(row)).collect()
}

#[test]
fn evaluation_settings_leave_the_training_run_as_it_is() {
    let base =
        ["--config", "dqn", "env=gridworld_apple", "reward=shaped", "num_train_steps=600", "learning_starts=100"];
    let common = ["log_every=200", "buffer_size=500", "epsilon_decay_steps=400", "epsilon_end=0.2"];
    let go = |name: &str, eval: &[&str]| {
        let dir = tmp(name);
        let out = bin().args(base).args(common).args(eval).arg(format!("run_dir={}", dir.display())).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        dir
    };
    let a = go("eval-a", &["eval_every=300", "num_eval_episodes=3"]);
    let b = go("eval-b", &["eval_every=100", "num_eval_episodes=7"]);
    let c = go("eval-c", &["eval_every=600", "num_eval_episodes=3"]);
    let train = without_time(&a.join("train.csv"));
    assert!(train.len() > 5, "episodes were logged");
    for other in [&b, &c] {
        assert_eq!(without_time(&other.join("train.csv")), train, "train.csv of {}", other.display());
        assert_eq!(without_time(&other.join("learner.csv")), without_time(&a.join("learner.csv")));
        let greedy = std::fs::read_to_string(other.join("greedy_episode.txt")).unwrap();
        assert_eq!(greedy, std::fs::read_to_string(a.join("greedy_episode.txt")).unwrap());
    }
    // learner.csv: a row every log_every env steps, at that step.
    let learner = without_time(&a.join("learner.csv"));
    assert_eq!(learner[0][..2], ["frame", "step"]);
    let at: Vec<(&str, &str)> = learner[1..].iter().map(|r| (r[0].as_str(), r[1].as_str())).collect();
    assert_eq!(at, [("200", "200"), ("400", "400"), ("600", "600")]);
    // The evaluation at 600 with the same episodes does not depend on the ones before it.
    let (ea, ec) = (without_time(&a.join("eval.csv")), without_time(&c.join("eval.csv")));
    assert_eq!((ea.len(), ec.len()), (4, 3), "evaluations at 0, 300, 600 and at 0, 600");
    assert_eq!(ea.last(), ec.last());
    // A row's ε is that of its episode's last env step (0-based: frame − 1), linear then flat.
    let cfg = dqn_config(&["epsilon_decay_steps=400", "epsilon_end=0.2"]);
    let col = |name: &str| train[0].iter().position(|h| h == name).unwrap();
    let (frame, eps) = (col("frame"), col("epsilon"));
    for row in &train[1..] {
        let f: u64 = row[frame].parse().unwrap();
        let e: f64 = row[eps].parse().unwrap();
        assert!((e - epsilon(&cfg, f - 1)).abs() < 1e-12, "frame {f}: ε {e} vs {}", epsilon(&cfg, f - 1));
    }
    assert!(train[1..].iter().any(|r| r[frame].parse::<u64>().unwrap() < 400), "an episode ends while ε decays");
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The run leaves a checkpoint at every evaluation; `hammerlab eval` loads
/// the last and, on the same layouts and tie stream, repeats the run's final
/// evaluation episode for episode (means in eval.csv, episodes in reeval_1.csv).
#[test]
fn the_checkpoint_reevaluates_to_the_final_evaluation() {
    let dir = crate::common::tmp("dqn-ckpt");
    let out = crate::common::bin()
        .args(["--config", "dqn", "env=gridworld_mines", "num_train_steps=1500", "eval_every=500"])
        .args(["learning_starts=200", "epsilon_decay_steps=1000", "num_eval_episodes=12", "hidden_dim=32"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("checkpoint.safetensors").is_file());
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let header: Vec<&str> = eval.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = eval.lines().last().unwrap().split(',').collect();
    let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()].parse::<f64>().unwrap();
    let again = crate::common::bin().arg("eval").arg(&dir).output().unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let re = std::fs::read_to_string(dir.join("reeval_1.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        re.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 12);
    let mean = |i: usize| rows.iter().map(|r| r[i]).sum::<f64>() / rows.len() as f64;
    assert!((mean(2) - col("episode_success")).abs() < 1e-9, "success {} vs {}", mean(2), col("episode_success"));
    assert!((mean(3) - col("episode_length")).abs() < 1e-9, "length {} vs {}", mean(3), col("episode_length"));
    assert!((mean(1) - col("episode_reward")).abs() < 1e-9, "return {} vs {}", mean(1), col("episode_reward"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn argmax_ties_takes_the_best_and_draws_only_among_equal_bests() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let untouched = rng.clone();
    assert_eq!(argmax_ties(&[0.1, 0.3, 0.9, 0.2], &mut rng), 2);
    assert_eq!(argmax_ties(&[-1.0, -3.0, -2.0], &mut rng), 0);
    assert_eq!(rng.gen::<u64>(), untouched.clone().gen::<u64>(), "a unique best draws nothing");
    let mut seen = [0usize; 4];
    for _ in 0..4000 {
        seen[argmax_ties(&[1.0, 0.0, 1.0, 1.0], &mut rng)] += 1;
    }
    assert_eq!(seen[1], 0, "{seen:?}");
    for a in [0, 2, 3] {
        assert!((1200..1470).contains(&seen[a]), "ties drawn uniformly: {seen:?}");
    }
}

#[test]
fn epsilon_greedy_explores_at_rate_epsilon_and_greedy_is_the_argmax() {
    let cfg = dqn_config(&["seed=4"]);
    let (obs_dim, n) = cfg.env.dims();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // Inputs spread wide enough that the untrained net's argmax varies.
    let inputs: Vec<Vec<f32>> =
        (0..200).map(|_| (0..obs_dim).map(|_| rng.gen_range(-20.0f32..20.0)).collect()).collect();
    let mut agent = Agent::new(&cfg).unwrap();
    let best = |agent: &Agent, o: &[f32]| {
        let q = agent.q_values(o).unwrap();
        (0..n).max_by(|&a, &b| q[a].total_cmp(&q[b])).unwrap()
    };
    let argmaxes: std::collections::BTreeSet<usize> = inputs.iter().map(|o| best(&agent, o)).collect();
    assert!(argmaxes.len() >= 3, "the inputs must tell actions apart: {argmaxes:?}");
    let mut eval_rng = ChaCha8Rng::seed_from_u64(5);
    for o in &inputs {
        assert_eq!(agent.greedy(o, &mut eval_rng).unwrap(), best(&agent, o));
        assert_eq!(agent.act(o, 0.0).unwrap(), best(&agent, o), "ε = 0 is greedy");
    }
    // ε = 1: uniform over every action; ε = 0.25: a non-greedy action 0.25·(n − 1)/n of the time.
    for (eps, want) in [(1.0, (n - 1) as f64 / n as f64), (0.25, 0.25 * (n - 1) as f64 / n as f64)] {
        let mut counts = vec![0usize; n];
        let mut other = 0;
        let draws = 8000;
        for k in 0..draws {
            let o = &inputs[k % inputs.len()];
            let a = agent.act(o, eps).unwrap();
            counts[a] += 1;
            other += usize::from(a != best(&agent, o));
        }
        let rate = other as f64 / draws as f64;
        assert!((rate - want).abs() < 0.025, "ε = {eps}: non-greedy share {rate:.3}, want {want:.3}");
        assert!(counts.iter().all(|&c| c > 0), "ε = {eps}: {counts:?}");
    }
    // ε = 0 leaves the agent's stream alone: the exploring actions after greedy ones
    // are those of a fresh agent.
    let mut fresh = Agent::new(&cfg).unwrap();
    let mut used = Agent::new(&cfg).unwrap();
    for o in &inputs[..20] {
        used.act(o, 0.0).unwrap();
    }
    let a: Vec<usize> = inputs.iter().map(|o| fresh.act(o, 1.0).unwrap()).collect();
    let b: Vec<usize> = inputs.iter().map(|o| used.act(o, 1.0).unwrap()).collect();
    assert_eq!(a, b);
}
