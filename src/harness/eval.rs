//! One evaluation point of a hammer run: evaluate the policy's mean action,
//! write the `eval.csv` row, save the checkpoint, render the video, and (when
//! the run goes on) write the resume snapshot.
//!
//! The evaluation protocol: episode k of every evaluation starts from env
//! seed `derive(seed, "eval", k)`, i.e. the same start states each time, so
//! curves compare one fixed set of tasks (`eval_fresh_starts=true`: new start
//! states per evaluation, drawn from the frame count).

use super::logs::{EvalRow, HammerLogs};
use super::{save_snapshot, Clock};
use crate::envs::hammer::HammerConfig;
use crate::envs::vec::Workers;
use crate::harness::evaluate::{evaluate, film_episodes, EpisodeStats, EvalResult, Filming};
use crate::logging::RunDir;
use crate::seeding::derive;
use crate::sim::Model;
use crate::snapshot::Resumable;
use anyhow::Result;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The env seeds of an evaluation at `frame`: fixed (`fresh` false, the
/// default) or new per evaluation.
pub fn eval_seeds(seed: u64, episodes: usize, frame: u64, fresh: bool) -> Vec<u64> {
    let base = if fresh { derive(seed, "eval_fresh", frame) } else { seed };
    crate::harness::evaluate::eval_seeds(base, episodes)
}

/// How a run evaluates.
pub struct Evaluator {
    pub model: Arc<Model>,
    pub env: HammerConfig,
    pub seed: u64,
    pub episodes: usize,
    /// Episodes evaluated at once (`eval_workers`; 0 = every core).
    pub workers: usize,
    /// The threads they run on: the evaluator's own pool, or one shared with
    /// the run's env workers ([`Evaluator::on_pool`]).
    pub pool: Arc<Workers>,
    pub fresh_starts: bool,
    pub save_video: bool,
}

/// Where in the run an evaluation falls.
#[derive(Debug, Clone, Copy)]
pub struct At {
    pub frame: u64,
    pub step: u64,
    /// Training episodes finished so far.
    pub episode: u64,
    /// The run's last step: no snapshot follows.
    pub last: bool,
}

impl Evaluator {
    /// A hammer job's evaluator, from its config's `seed`, `num_eval_episodes`,
    /// `eval_workers`, `eval_fresh_starts` and `save_video`.
    pub fn new(model: Arc<Model>, env: &HammerConfig, seed: u64, episodes: usize, workers: usize) -> Result<Self> {
        let pool = Arc::new(Workers::new(Self::threads(workers, episodes))?);
        Ok(Self::on_pool(model, env, seed, episodes, workers, pool))
    }

    /// Episodes evaluated at once for `eval_workers` = `workers` (0: every
    /// core), never more than there are episodes.
    pub fn threads(workers: usize, episodes: usize) -> usize {
        crate::harness::evaluate::workers(workers).min(episodes.max(1))
    }

    /// As [`Evaluator::new`], on `pool` (shared with the run's env workers):
    /// as many episodes at once as [`Evaluator::threads`], up to the pool's threads.
    pub fn on_pool(
        model: Arc<Model>,
        env: &HammerConfig,
        seed: u64,
        episodes: usize,
        workers: usize,
        pool: Arc<Workers>,
    ) -> Self {
        let workers = Self::threads(workers, episodes);
        Evaluator { model, env: env.clone(), seed, episodes, workers, pool, fresh_starts: false, save_video: false }
    }

    /// With `fresh_starts` and `save_video` set.
    pub fn with(self, fresh_starts: bool, save_video: bool) -> Self {
        Evaluator { fresh_starts, save_video, ..self }
    }

    /// Evaluate `policy`, log it, checkpoint (`checkpoint(path)` writes the
    /// networks), render `videos/eval_{frame}.mp4` if asked, then snapshot
    /// `parts` unless this is the last evaluation.
    #[allow(clippy::too_many_arguments)]
    pub fn step<P>(
        &self,
        run: &mut RunDir,
        logs: &mut HammerLogs,
        policy: &P,
        at: At,
        clock: &Clock,
        checkpoint: impl FnOnce(&Path) -> Result<()>,
        parts: &[(&str, &dyn Resumable)],
    ) -> Result<EvalResult>
    where
        P: Fn(&[f32; 39]) -> Result<[f32; 4]> + Sync,
    {
        let t0 = Instant::now();
        let seeds = eval_seeds(self.seed, self.episodes, at.frame, self.fresh_starts);
        let r = evaluate(&self.model, &self.env, &seeds, &self.pool, self.workers, policy)?;
        logs.eval.write(&EvalRow {
            frame: at.frame,
            step: at.step,
            episode: at.episode,
            episode_reward: r.mean_reward,
            episode_success: r.success_rate,
            episode_length: r.mean_length * self.env.action_repeat as f64,
            total_time: clock.elapsed(),
            eval_time: t0.elapsed().as_secs_f64(),
        })?;
        run.note(&format!(
            "eval frame {}: success {:.3} reward {:.3} ({:.1} s)",
            at.frame,
            r.success_rate,
            r.mean_reward,
            t0.elapsed().as_secs_f64()
        ))?;
        checkpoint(&run.file("checkpoint.safetensors"))?;
        if self.save_video {
            let path = run.file(&format!("videos/eval_{}.mp4", at.frame));
            let seed = seeds.first().copied().unwrap_or(0);
            film_episodes(&self.model, &self.env, &Default::default(), &[seed], policy, &path)?;
            run.note_video(&path)?;
        }
        if !at.last {
            save_snapshot(run, logs.marks()?, clock, parts)?;
        }
        Ok(r)
    }

    /// `hammerlab eval RUN_DIR`: the checkpoint's policy on the run's evaluation
    /// episodes (those of frame 0), and with `save_video` MP4s of three of them.
    /// Lengths are in frames (agent steps × `action_repeat`), as `eval.csv`'s.
    pub fn reevaluate<P>(&self, run_dir: &Path, policy: &P) -> Result<EvalResult>
    where
        P: Fn(&[f32; 39]) -> Result<[f32; 4]> + Sync,
    {
        let seeds = eval_seeds(self.seed, self.episodes, 0, self.fresh_starts);
        let mut r = evaluate(&self.model, &self.env, &seeds, &self.pool, self.workers, policy)?;
        let repeat = self.env.action_repeat;
        r.episodes.iter_mut().for_each(|e| e.length *= repeat);
        r.mean_length *= repeat as f64;
        if self.save_video {
            for (k, s) in seeds.iter().enumerate().take(3) {
                let path = run_dir.join(format!("videos/reeval_{k}.mp4"));
                film_episodes(&self.model, &self.env, &Default::default(), &[*s], policy, &path)?;
                println!("video: {}", path.display());
            }
        }
        Ok(r)
    }

    /// `hammerlab render --policy RUN_DIR`: the first `film.episodes` of the
    /// run's evaluation episodes (those of frame 0) in one MP4 at `film.out`.
    pub fn film<P>(&self, policy: &P, film: &Filming) -> Result<Vec<EpisodeStats>>
    where
        P: Fn(&[f32; 39]) -> Result<[f32; 4]>,
    {
        let seeds = eval_seeds(self.seed, film.episodes, 0, self.fresh_starts);
        film_episodes(&self.model, &self.env, &film.view, &seeds, policy, &film.out)
    }
}

#[cfg(test)]
mod tests {
    use super::eval_seeds;

    #[test]
    fn fixed_start_states_unless_fresh() {
        assert_eq!(eval_seeds(1, 5, 0, false), eval_seeds(1, 5, 2000, false));
        assert_eq!(eval_seeds(1, 5, 0, false), crate::harness::evaluate::eval_seeds(1, 5));
        assert_ne!(eval_seeds(1, 5, 2000, true), eval_seeds(1, 5, 4000, true));
        assert_eq!(eval_seeds(1, 5, 2000, true), eval_seeds(1, 5, 2000, true));
        assert_ne!(eval_seeds(1, 5, 0, true), eval_seeds(1, 5, 0, false));
    }
}
