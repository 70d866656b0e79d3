//! What the `off_policy` job writes and reads besides its loop: `learner.csv`'s
//! row, the checkpoint and resume state, and the `eval` and `render --policy`
//! entry points.

use super::{Agent, OffPolicyConfig};
use crate::envs::hammer::HammerEnv;
use crate::harness::eval::Evaluator;
use crate::harness::evaluate::{mean_action, EpisodeStats, EvalResult, Filming};
use crate::logging::Mean;
use crate::nets::{Checkpoint, Params};
use crate::seeding::RngState;
use crate::snapshot::{Resumable, State};
use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Networks, targets, optimiser moments and RNG.
impl Resumable for Agent {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_nets(key, &self.nets());
        let actor_adam = st.put_adam(&format!("{key}/adam/actor"), &self.actor_opt)?;
        let critic_adams = self
            .critic_opts
            .iter()
            .enumerate()
            .map(|(i, o)| st.put_adam(&format!("{key}/adam/critic{i}"), o))
            .collect::<Result<Vec<_>>>()?;
        st.put_meta(key, &AgentState { rng: RngState::of(&self.rng), actor_adam, critic_adams })
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let s: AgentState = st.meta(key)?;
        st.load_nets(key, &self.nets())?;
        st.load_adam(&format!("{key}/adam/actor"), &mut self.actor_opt, &s.actor_adam)?;
        if s.critic_adams.len() != self.critic_opts.len() {
            bail!("resume state has {} critic optimisers, the agent {}", s.critic_adams.len(), self.critic_opts.len());
        }
        for (i, (o, t)) in self.critic_opts.iter_mut().zip(&s.critic_adams).enumerate() {
            st.load_adam(&format!("{key}/adam/critic{i}"), o, t)?;
        }
        self.rng = s.rng.restore()?;
        Ok(())
    }
}

/// The agent's non-array resume state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentState {
    rng: RngState,
    actor_adam: Vec<u64>,
    critic_adams: Vec<Vec<u64>>,
}

impl Checkpoint for Agent {
    fn nets(&self) -> Vec<(&'static str, &dyn Params)> {
        vec![("actor", &self.actor), ("critic", &self.critics), ("critic_target", &self.targets)]
    }
}

crate::csv_row! {
    /// `learner.csv`: learner metrics, averaged over the steps since the last row.
    #[derive(Debug, Default, Clone, Serialize, Deserialize)]
    pub struct LearnerRow {
        pub frame: u64,
        pub step: u64,
        pub critic_loss: Mean,
        pub critic_q_mean: Mean,
        pub target_q_mean: Mean,
        pub actor_loss: Mean,
        pub bc_loss: Mean,
    }
}

/// `hammerlab eval RUN_DIR`: re-evaluate a run's checkpoint.
pub fn eval_checkpoint(cfg: &OffPolicyConfig, run_dir: &Path) -> Result<EvalResult> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let evaluator =
        Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, cfg.num_eval_episodes, cfg.eval_workers)?
            .with(cfg.eval_fresh_starts, cfg.save_video);
    let r = evaluator.reevaluate(run_dir, &mean_action(&agent.actor, Some(cfg.agent.stddev)));
    r
}

/// `hammerlab render --policy RUN_DIR`: the checkpoint's mean action filmed
/// on the run's first evaluation episodes.
pub fn render_checkpoint(cfg: &OffPolicyConfig, run_dir: &Path, film: &Filming) -> Result<Vec<EpisodeStats>> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let evaluator = Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, film.episodes, 1)?
        .with(cfg.eval_fresh_starts, false);
    let stats = evaluator.film(&mean_action(&agent.actor, Some(cfg.agent.stddev)), film);
    stats
}

/// The start lines of `log.txt`: the demos and the learner's shape; where a
/// resumed run goes on (`resumed_at`: frame and step).
pub(super) fn announce(
    cfg: &OffPolicyConfig,
    run: &mut crate::logging::RunDir,
    demo_buf: &crate::buffers::replay::ReplayBuffer,
    resumed_at: Option<(u64, u64)>,
) -> Result<()> {
    let (episodes, transitions) = (demo_buf.num_episodes(), demo_buf.len());
    let (n, utd, frames) = (cfg.agent.num_critics, cfg.utd, cfg.num_train_frames);
    run.say(&format!(
        "off_policy: {episodes} demos ({transitions} transitions), N={n} critics, utd={utd}, {frames} frames"
    ))?;
    if let Some((frame, step)) = resumed_at {
        run.say(&format!("resuming at frame {frame} (step {step}) from {}", crate::snapshot::FILE))?;
    }
    Ok(())
}
