//! The training env of the hammer jobs with a replayable record of its
//! current episode, which is how a resume snapshot saves the simulator.
//!
//! The env is not snapshotted field by field: the [`EpisodeRecord`] keeps the
//! env's RNG as it was before the current episode's reset and the actions
//! taken since. MuJoCo is deterministic, so resetting an env with that RNG
//! and replaying the actions rebuilds the same simulator state bit for bit,
//! mid-episode included; the saved observation checks that it did.

use crate::envs::hammer::{HammerConfig, HammerEnv, StepOut};
use crate::seeding::RngState;
use crate::sim::Model;
use crate::snapshot::{Resumable, State};
use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The current training episode as a record: the env's RNG before its reset
/// and every action since.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub rng_before_reset: RngState,
    /// Actions of this episode, flattened (`len × act_dim`).
    pub actions: Vec<f32>,
    /// In a snapshot: the observation the actions lead to, checked on replay
    /// (a changed scene, MuJoCo build or CPU would not replay to it).
    #[serde(default)]
    pub obs: Vec<f32>,
}

/// A hammer env that records its episode.
pub struct RecordedEnv {
    env: HammerEnv,
    record: EpisodeRecord,
    obs: [f32; 39],
}

impl RecordedEnv {
    /// A new env seeded `seed`, reset.
    pub fn new(model: Arc<Model>, cfg: &HammerConfig, seed: u64) -> Result<Self> {
        let env = HammerEnv::with_model(model, cfg, seed)?;
        let record = EpisodeRecord { rng_before_reset: RngState::of(env.rng()), actions: Vec::new(), obs: Vec::new() };
        let mut recorded = RecordedEnv { env, record, obs: [0.0; 39] };
        recorded.reset()?;
        Ok(recorded)
    }

    /// Start a new episode (the record restarts from the env's RNG now).
    pub fn reset(&mut self) -> Result<&[f32; 39]> {
        self.record =
            EpisodeRecord { rng_before_reset: RngState::of(self.env.rng()), actions: Vec::new(), obs: Vec::new() };
        self.obs = self.env.reset()?;
        Ok(&self.obs)
    }

    /// Step with `action` and record it. At an episode end the env stays there
    /// until [`RecordedEnv::reset`].
    pub fn step(&mut self, action: &[f32; 4]) -> Result<StepOut> {
        let out = self.env.step(action)?;
        self.record.actions.extend_from_slice(action);
        self.obs = out.obs;
        Ok(out)
    }

    /// The current observation.
    pub fn obs(&self) -> &[f32; 39] {
        &self.obs
    }

    /// Bring the env to where `record` stands; returns the observation there.
    fn replay(&mut self, record: &EpisodeRecord) -> Result<[f32; 39]> {
        if !record.actions.len().is_multiple_of(HammerEnv::ACT_DIM) {
            bail!("resume state: {} recorded action values, not whole actions", record.actions.len());
        }
        self.env.set_rng(record.rng_before_reset.restore()?);
        let mut obs = self.env.reset()?;
        for a in record.actions.chunks_exact(HammerEnv::ACT_DIM) {
            let out = self.env.step(&[a[0], a[1], a[2], a[3]])?;
            if out.done {
                bail!("resume state: the recorded episode ends before its last action");
            }
            obs = out.obs;
        }
        if !record.obs.is_empty() && record.obs != obs {
            bail!(
                "resume state: replaying the current episode does not reach the saved observation \
                 (scene, MuJoCo or CPU changed since the snapshot?); cannot resume exactly"
            );
        }
        Ok(obs)
    }
}

impl Resumable for RecordedEnv {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_meta(key, &EpisodeRecord { obs: self.obs.to_vec(), ..self.record.clone() })
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let record: EpisodeRecord = st.meta(key)?;
        self.obs = self.replay(&record)?;
        self.record = EpisodeRecord { obs: Vec::new(), ..record };
        Ok(())
    }
}
