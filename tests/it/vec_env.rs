//! `envs::vec`: every env of the crate behind the `Env` trait, stepped by a
//! `VecEnv` on two threads, gives what stepping each env alone gives.

use hammerlab::config::{cfgs_dir, compose};
use hammerlab::envs::cartpole::{CartPole, CartPoleConfig};
use hammerlab::envs::fetch::{FetchConfig, FetchEnv, FetchTask};
use hammerlab::envs::gridworlds::GridEnv;
use hammerlab::envs::hammer::{HammerConfig, HammerEnv};
use hammerlab::envs::vec::{Env, VecEnv, Workers};
use std::fmt::Debug;
use std::sync::Arc;

/// `n` envs made by `make(k)` (reset), stepped `steps` times with action
/// `act(k, t)`: once alone, one after the other, and once as a `VecEnv` on two
/// threads; the outcomes (Debug text: every field) must agree, and some
/// episode must have ended (so that the reset inside `VecEnv::step` ran).
fn same_as_alone<E, M, A>(make: M, act: A, n: usize, steps: usize)
where
    E: Env,
    E::Out: Debug,
    M: Fn(u64) -> E,
    A: Fn(usize, usize) -> E::Action,
{
    let mut alone: Vec<Vec<String>> = vec![Vec::new(); n];
    let mut ended = 0;
    for (k, outs) in alone.iter_mut().enumerate() {
        let mut env = make(k as u64);
        for t in 0..steps {
            let out = env.step_with(&act(k, t)).unwrap();
            if E::ends_episode(&out) {
                env.reset_episode().unwrap();
                ended += 1;
            }
            outs.push(format!("{out:?}"));
        }
    }
    assert!(ended > 0, "no episode ended in {steps} steps: the reset path is not covered");
    let envs: Vec<E> = (0..n as u64).map(&make).collect();
    let mut v = VecEnv::new(envs, Arc::new(Workers::new(2).unwrap()), 2).unwrap();
    for t in 0..steps {
        let acts: Vec<E::Action> = (0..n).map(|k| act(k, t)).collect();
        for (k, out) in v.step(&acts).unwrap().iter().enumerate() {
            assert_eq!(format!("{out:?}"), alone[k][t], "env {k}, step {t}");
        }
    }
}

fn wave(k: usize, t: usize) -> [f32; 4] {
    let s = ((t + 3 * k) as f32 * 0.37).sin();
    [s, -s * 0.5, (s * 1.7).cos() - 0.5, if t % 7 < 3 { 1.0 } else { -1.0 }]
}

#[test]
fn hammer_envs_on_two_threads() {
    let cfg = HammerConfig::default();
    let model = HammerEnv::load_model(&cfg).unwrap();
    let make = |seed| {
        let mut e = HammerEnv::with_model(model.clone(), &cfg, 10 + seed).unwrap();
        e.reset().unwrap();
        e
    };
    same_as_alone(make, wave, 3, cfg.episode_length + 5);
}

#[test]
fn cartpole_envs_on_two_threads() {
    let cfg = CartPoleConfig { max_steps: 200, init_state: None };
    let make = |seed| {
        let mut e = CartPole::new(&cfg, seed);
        e.reset();
        e
    };
    same_as_alone(make, |k, t| (t * 7 + k) % 3 % 2, 4, 120);
}

#[test]
fn gridworld_envs_on_two_threads() {
    for env in ["gridworld_apple", "gridworld_mines"] {
        let c: hammerlab::algos::dqn::DqnConfig =
            compose(&cfgs_dir(), "dqn", &[format!("env={env}")]).unwrap().typed().unwrap();
        let make = |seed| {
            let mut e = GridEnv::new(&c.env, c.reward, c.gamma, seed);
            e.reset();
            e
        };
        same_as_alone(make, |k, t| (t * 5 + k * 3 + t / 4) % 4, 3, 400);
    }
}

#[test]
fn fetch_envs_on_two_threads() {
    let cfg = FetchConfig {
        name: FetchTask::FetchPush,
        max_episode_steps: 20,
        distance_threshold: 0.05,
        target_range: 0.15,
        obj_range: 0.15,
    };
    let model = hammerlab::envs::fetch::load_model(cfg.name).unwrap();
    let make = |seed| {
        let mut e = FetchEnv::with_model(model.clone(), &cfg, seed).unwrap();
        e.reset().unwrap();
        e
    };
    same_as_alone(make, wave, 2, 45);
}

/// PPO's collection with `num_envs = 2` stores, at each episode's end, the
/// observation the last step led to, before the env's reset (GAE bootstraps
/// from it with `ppo.bootstrap_time_limit=true`): each env's segment equals
/// a lone env with the same seed stepped with the same actions, row by row.
#[test]
fn ppo_collection_keeps_each_episodes_last_observation() {
    use hammerlab::algos::ppo::{collect, Agent, LoopState, OnPolicyConfig, PpoRow};
    use hammerlab::envs::hammer::OBS;
    use hammerlab::envs::recorded::RecordedEnv;
    use hammerlab::harness::{logs::HammerLogs, schedule::Until, Clock};
    let cfg: OnPolicyConfig = compose(&cfgs_dir(), "on_policy", &["num_envs=2".to_string()]).unwrap().typed().unwrap();
    let model = HammerEnv::load_model(&cfg.env).unwrap();
    let make = |k: u64| RecordedEnv::new(model.clone(), &cfg.env, 40 + k).unwrap();
    let mut venv = VecEnv::new(vec![make(0), make(1)], Arc::new(Workers::new(2).unwrap()), 2).unwrap();
    let mut agent = Agent::new(&cfg.agent, cfg.seed).unwrap();
    let dir = crate::common::tmp("ppo");
    let mut run = hammerlab::logging::RunDir::create(dir.clone(), "").unwrap();
    let mut logs = HammerLogs::open::<PpoRow>(&mut run, None, "ppo.csv").unwrap();
    let until = Until::frames(cfg.num_train_frames, cfg.env.action_repeat);
    // An odd count: env 0 takes the one step over (steps / 2 + 1, then steps / 2).
    let steps = 2 * (cfg.env.episode_length + 7) + 1;
    let mut ls = LoopState::default();
    let segments = collect(&mut agent, &mut venv, steps, &mut ls, &mut logs, (&until, &Clock::start())).unwrap();
    assert_eq!(ls.step(), steps as u64, "every agent step is counted once");
    let mut ends = 0;
    for (k, seg) in segments.iter().enumerate() {
        let mut lone = make(k as u64);
        assert_eq!(seg.rows.len(), steps / 2 + usize::from(k == 0), "env {k}'s share of {steps} steps");
        assert_eq!(seg.next_obs.len(), seg.rows.len() * OBS);
        for (t, (obs, act, _, reward, done)) in seg.rows.iter().enumerate() {
            assert_eq!(obs, lone.obs(), "env {k}, step {t}: the observation acted on");
            let out = lone.step(act).unwrap();
            assert_eq!(&seg.next_obs[t * OBS..(t + 1) * OBS], &out.obs[..], "env {k}, step {t}: the next observation");
            assert_eq!((*reward, *done), (out.reward, out.done), "env {k}, step {t}");
            if out.done {
                assert_ne!(lone.reset().unwrap(), &out.obs, "a reset moves the env");
                ends += 1;
            }
        }
    }
    assert_eq!(ends, 2, "each env ended one episode inside the rollout");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every env states its spaces (as its config does: the DQN, A2C and HER
/// networks are sized by them), and what it does fits them: the observation's
/// length (a goal env's goals beside it), the actions it takes and refuses.
#[test]
fn every_env_states_spaces_that_its_steps_fit() {
    use hammerlab::envs::vec::{ActionSpace, Env, Spaces};
    use hammerlab::envs::{cartpole, fetch, gridworlds, hammer};
    let cfgs = cfgs_dir();
    let typed = |name: &str, o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        compose(&cfgs, name, &o).unwrap()
    };
    // The hammer: 39 numbers, 4 actions in [−1, 1].
    let on: hammerlab::algos::ppo::OnPolicyConfig = typed("on_policy", &[]).typed().unwrap();
    let mut h = hammer::HammerEnv::new(&on.env, 1).unwrap();
    assert_eq!(h.spaces(), Spaces { obs_dim: 39, action: ActionSpace::unit_box(4), goal_dim: None });
    assert_eq!(h.spaces(), hammer::HammerConfig::spaces());
    assert_eq!(h.reset().unwrap().len(), h.spaces().obs_dim);
    assert!(h.spaces().action.contains(&[1.0, -1.0, 0.0, 0.5]) && !h.spaces().action.contains(&[1.5, 0.0, 0.0, 0.0]));
    // Fetch reach and push: their own observation lengths, 3-number goals.
    for (task, obs_dim) in [("fetch_reach", 10), ("fetch_push", 25)] {
        let her: hammerlab::algos::ddpg_her::HerJobConfig = typed("her", &[&format!("env={task}")]).typed().unwrap();
        let mut f = fetch::FetchEnv::new(&her.env, 1).unwrap();
        let sp = f.spaces();
        assert_eq!(sp, her.env.spaces(), "the env's config states the env's spaces");
        assert_eq!((sp.obs_dim, sp.goal_dim, sp.action.dim(), sp.action.is_discrete()), (obs_dim, Some(3), 4, false));
        let o = f.reset().unwrap();
        assert_eq!((o.observation.len(), o.desired_goal.len()), (obs_dim, 3));
        let s = f.step(&[0.1, -0.2, 0.3, 0.0]).unwrap();
        assert_eq!(s.obs.observation.len(), obs_dim);
    }
    // Cart-pole: 4 numbers, actions 0 and 1; 2 is refused.
    let a2c: hammerlab::algos::a2c::A2cConfig = typed("a2c", &[]).typed().unwrap();
    let mut c = cartpole::CartPole::new(&a2c.env, 1);
    assert_eq!(c.spaces(), Spaces { obs_dim: 4, action: ActionSpace::Discrete(2), goal_dim: None });
    assert_eq!(c.spaces(), cartpole::CartPoleConfig::spaces());
    c.reset();
    assert!(c.spaces().action.contains(&[1.0]) && !c.spaces().action.contains(&[2.0]));
    assert!(c.step(2).is_err());
    assert_eq!(c.step(1).unwrap().obs.len(), 4);
    // The custom gridworlds: their planes flattened; 5 actions with the apple, 4 with the mines.
    for (env, n) in [("gridworld_apple", 5), ("gridworld_mines", 4)] {
        let dqn: hammerlab::algos::dqn::DqnConfig = typed("dqn", &[&format!("env={env}")]).typed().unwrap();
        let mut g = gridworlds::GridEnv::new(&dqn.env, dqn.reward, dqn.gamma, 1);
        let sp = g.spaces();
        assert_eq!(sp, dqn.env.spaces(), "the env's config states the env's spaces");
        assert_eq!((sp.action.clone(), sp.goal_dim), (ActionSpace::Discrete(n), None));
        assert_eq!(g.reset().len(), sp.obs_dim);
        assert_eq!(g.step(n - 1).unwrap().obs.len(), sp.obs_dim);
    }
}
