//! Training episodes as the hammer jobs count them: reward and length summed
//! per step, one `train.csv` row per finished episode.

use crate::logging::CsvLog;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::time::Instant;

crate::csv_row! {
    /// `train.csv` of the hammer jobs: one row per training episode.
    pub struct TrainRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub episode_reward: f64,
        /// In frames.
        pub episode_length: u64,
        /// Frames per second since the previous episode ended.
        pub fps: f64,
        pub total_time: f64,
        /// Transitions in the replay buffer (off-policy) or the rollout so far (PPO).
        pub buffer_size: usize,
    }
}

/// The episodes so far and the one under way.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct Episodes {
    /// Finished episodes.
    pub count: u64,
    reward: f64,
    /// Agent steps of the current episode.
    len: u64,
    /// Envs 1.. of a vectorised run (`num_envs` > 1): the reward and agent
    /// steps of each one's current episode (env 0's are the two above).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    others: Vec<(f64, u64)>,
    /// Since when, and from which frame, the fps column counts.
    #[serde(skip)]
    clock: Option<(Instant, u64)>,
    /// Inside a lockstep tick of several envs ([`Episodes::new_tick`]): the fps
    /// of the tick's first finished episode, which its other rows share (they
    /// end at the same moment). `None` outside ticks.
    #[serde(skip)]
    tick_fps: Option<Option<f64>>,
}

impl Episodes {
    /// Start the fps clock at `frame` (when training starts or resumes).
    pub fn start_clock(&mut self, frame: u64) {
        self.clock = Some((Instant::now(), frame));
    }

    /// One agent step of the current episode.
    pub fn step(&mut self, reward: f32) {
        self.step_env(0, reward);
    }

    /// A lockstep tick of several envs begins: episodes that end in it share
    /// one fps value (without, the second of two envs ending together would
    /// divide its frame by the microseconds since the first).
    pub fn new_tick(&mut self) {
        self.tick_fps = Some(None);
    }

    /// One agent step of env `env`'s current episode (`num_envs` > 1).
    pub fn step_env(&mut self, env: usize, reward: f32) {
        let (r, len) = self.current(env);
        *r += f64::from(reward);
        *len += 1;
    }

    fn current(&mut self, env: usize) -> (&mut f64, &mut u64) {
        if env == 0 {
            return (&mut self.reward, &mut self.len);
        }
        if self.others.len() < env {
            self.others.resize(env, (0.0, 0));
        }
        let (r, len) = &mut self.others[env - 1];
        (r, len)
    }

    /// The current episode ended at `frame` / `step` (counted after its last
    /// step): write its row and start counting the next.
    pub fn end(
        &mut self,
        log: &mut CsvLog,
        at: (u64, u64),
        repeat: u64,
        total_time: f64,
        buffer_size: usize,
    ) -> Result<()> {
        self.end_env(0, log, at, repeat, total_time, buffer_size)
    }

    /// [`Episodes::end`] for env `env`'s episode; `episode` counts the
    /// episodes of all envs, in the order they end.
    pub fn end_env(
        &mut self,
        env: usize,
        log: &mut CsvLog,
        (frame, step): (u64, u64),
        repeat: u64,
        total_time: f64,
        buffer_size: usize,
    ) -> Result<()> {
        let (reward, len) = {
            let (r, l) = self.current(env);
            (std::mem::take(r), std::mem::take(l))
        };
        self.count += 1;
        let fps = match self.tick_fps {
            Some(Some(fps)) => fps,
            _ => {
                let (t, f0) = self.clock.unwrap_or((Instant::now(), frame));
                let fps = (frame - f0) as f64 / t.elapsed().as_secs_f64().max(1e-9);
                self.clock = Some((Instant::now(), frame));
                if self.tick_fps.is_some() {
                    self.tick_fps = Some(Some(fps));
                }
                fps
            }
        };
        log.write(&TrainRow {
            frame,
            step,
            episode: self.count,
            episode_reward: reward,
            episode_length: len * repeat,
            fps,
            total_time,
            buffer_size,
        })?;
        Ok(())
    }
}
