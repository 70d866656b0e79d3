//! Episode-aware replay with n-step returns (DrQ-v2 `ReplayBuffer` semantics,
//! as the CS224R HW2 starter code uses it).
//!
//! Convention: an episode of T transitions is T+1 observations `o_0..o_T` and T
//! actions, rewards and discounts; transition t is `(o_t, a_t, r_t, d_t, o_{t+1})`.
//! `d_t` is the environment's discount (1 for the hammer task: the time limit is
//! not a terminal; 0 would mark a true terminal).
//!
//! Sampling draws a transition index uniformly over everything stored. The
//! n-step window from t takes k = min(n, T − t) steps — it never crosses the
//! episode end; near the end it is truncated there:
//!   reward   = Σ_{i<k} (Π_{j<i} γ·d_{t+j}) · r_{t+i}
//!   discount = Π_{j<k} γ·d_{t+j}             (γ^k when every d = 1)
//!   next_obs = o_{t+k}
//! so the target `reward + discount · Q̄(next_obs, ·)` still bootstraps from the
//! last observation of a time-limited episode (k < n steps taken, γ^k applied).
//!
//! Only whole episodes are sampled: online steps go through [`ReplayBuffer::push`]
//! and become sampleable when their episode ends (as in DrQ-v2, which stores an
//! episode on its last step). Capacity counts transitions; when it is exceeded the
//! oldest *whole* episodes are evicted (FIFO), so the demos, stored first, go first.
//! Memory is proportional to what is stored (growing `Vec`s, no preallocation).

use std::collections::VecDeque;

use crate::snapshot::{Resumable, State};
use candle_core::{bail, Device, Result, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct ReplayConfig {
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Maximum number of stored transitions.
    pub capacity: usize,
    /// n of the n-step return.
    pub nstep: usize,
    /// γ.
    pub gamma: f64,
    /// Seed of the sampling RNG.
    pub seed: u64,
}

/// A sampled minibatch, `B` rows.
pub struct Batch {
    /// `[B, obs_dim]`
    pub obs: Tensor,
    /// `[B, act_dim]`
    pub act: Tensor,
    /// n-step discounted reward, `[B, 1]`
    pub rew: Tensor,
    /// `[B, obs_dim]`, the observation k ≤ n steps later
    pub next_obs: Tensor,
    /// bootstrap factor Π γ·d over the k steps, `[B, 1]`
    pub discount: Tensor,
}

/// The non-array part of a replay buffer's resume snapshot.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReplayState {
    /// Transitions of each stored episode, oldest first, then of the unfinished one.
    pub lengths: Vec<usize>,
    /// Whether the last entry of `lengths` is the unfinished episode.
    pub pending: bool,
    /// Running index of the oldest stored transition.
    pub first: usize,
    pub rng: crate::seeding::RngState,
}

/// One n-step transition, unbatched (see [`ReplayBuffer::window`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub obs: Vec<f32>,
    pub act: Vec<f32>,
    pub rew: f32,
    pub discount: f32,
    pub next_obs: Vec<f32>,
}

struct Episode {
    /// (T+1) × obs_dim
    obs: Vec<f32>,
    /// T × act_dim
    act: Vec<f32>,
    rew: Vec<f32>,
    disc: Vec<f32>,
}

impl Episode {
    fn len(&self) -> usize {
        self.rew.len()
    }
}

pub struct ReplayBuffer {
    cfg: ReplayConfig,
    episodes: VecDeque<Episode>,
    /// Running index of each stored episode's first transition (for sampling by bisection).
    starts: VecDeque<usize>,
    /// Running index one past the last stored transition.
    end: usize,
    pending: Option<Episode>,
    rng: ChaCha8Rng,
}

impl ReplayBuffer {
    pub fn new(cfg: ReplayConfig) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Self { cfg, episodes: VecDeque::new(), starts: VecDeque::new(), end: 0, pending: None, rng }
    }

    pub fn config(&self) -> &ReplayConfig {
        &self.cfg
    }

    /// The sampling RNG (a snapshot of a buffer rebuilt from files saves only it).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Stored (sampleable) transitions.
    pub fn len(&self) -> usize {
        self.end - self.starts.front().copied().unwrap_or(self.end)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn num_episodes(&self) -> usize {
        self.episodes.len()
    }

    /// Store a whole episode: `obs` has one more row than `act`, `rew`, `discount`.
    pub fn add_episode<O: AsRef<[f32]>, A: AsRef<[f32]>>(
        &mut self,
        obs: &[O],
        act: &[A],
        rew: &[f32],
        discount: &[f32],
    ) -> Result<()> {
        let t = act.len();
        if obs.len() != t + 1 || rew.len() != t || discount.len() != t {
            bail!(
                "episode: {} obs, {} act, {} rew, {} discount (need T+1, T, T, T)",
                obs.len(),
                t,
                rew.len(),
                discount.len()
            );
        }
        if t == 0 {
            return Ok(());
        }
        let mut ep = Episode { obs: Vec::new(), act: Vec::new(), rew: rew.to_vec(), disc: discount.to_vec() };
        for o in obs {
            self.check(o.as_ref(), self.cfg.obs_dim, "obs")?;
            ep.obs.extend_from_slice(o.as_ref());
        }
        for a in act {
            self.check(a.as_ref(), self.cfg.act_dim, "act")?;
            ep.act.extend_from_slice(a.as_ref());
        }
        self.commit(ep);
        Ok(())
    }

    /// Begin an online episode with its first observation (drops an unfinished one).
    pub fn start_episode(&mut self, obs: &[f32]) -> Result<()> {
        self.check(obs, self.cfg.obs_dim, "obs")?;
        self.pending = Some(Episode { obs: obs.to_vec(), act: Vec::new(), rew: Vec::new(), disc: Vec::new() });
        Ok(())
    }

    /// Append one online transition; `episode_end` (terminal or time limit)
    /// commits the episode and makes it sampleable.
    pub fn push(&mut self, act: &[f32], rew: f32, discount: f32, next_obs: &[f32], episode_end: bool) -> Result<()> {
        self.check(act, self.cfg.act_dim, "act")?;
        self.check(next_obs, self.cfg.obs_dim, "obs")?;
        let Some(ep) = self.pending.as_mut() else { bail!("push before start_episode") };
        ep.act.extend_from_slice(act);
        ep.rew.push(rew);
        ep.disc.push(discount);
        ep.obs.extend_from_slice(next_obs);
        if episode_end {
            let ep = self.pending.take().expect("pending episode");
            self.commit(ep);
        }
        Ok(())
    }

    fn check(&self, row: &[f32], dim: usize, what: &str) -> Result<()> {
        if row.len() != dim {
            bail!("{what} row of {} values, expected {dim}", row.len());
        }
        Ok(())
    }

    fn commit(&mut self, ep: Episode) {
        self.starts.push_back(self.end);
        self.end += ep.len();
        self.episodes.push_back(ep);
        while self.len() > self.cfg.capacity && self.episodes.len() > 1 {
            self.episodes.pop_front();
            self.starts.pop_front();
        }
    }

    /// The n-step window from transition `t` of episode `e`: (reward, discount, next index).
    fn nstep(&self, ep: &Episode, t: usize) -> (f32, f32, usize) {
        let k = self.cfg.nstep.min(ep.len() - t);
        let (mut reward, mut discount) = (0f64, 1f64);
        for i in 0..k {
            reward += discount * ep.rew[t + i] as f64;
            discount *= ep.disc[t + i] as f64 * self.cfg.gamma;
        }
        (reward as f32, discount as f32, t + k)
    }

    /// `batch_size` transitions drawn uniformly (with replacement).
    pub fn sample(&mut self, batch_size: usize, device: &Device) -> Result<Batch> {
        if self.is_empty() {
            bail!("sampling an empty replay buffer");
        }
        let (od, ad) = (self.cfg.obs_dim, self.cfg.act_dim);
        let mut obs = Vec::with_capacity(batch_size * od);
        let mut next_obs = Vec::with_capacity(batch_size * od);
        let mut act = Vec::with_capacity(batch_size * ad);
        let mut rew = Vec::with_capacity(batch_size);
        let mut disc = Vec::with_capacity(batch_size);
        let first = self.starts[0];
        for _ in 0..batch_size {
            let u = first + self.rng.gen_range(0..self.len());
            let e = self.starts.partition_point(|&s| s <= u) - 1;
            let ep = &self.episodes[e];
            let t = u - self.starts[e];
            let (r, d, n) = self.nstep(ep, t);
            obs.extend_from_slice(&ep.obs[t * od..(t + 1) * od]);
            act.extend_from_slice(&ep.act[t * ad..(t + 1) * ad]);
            next_obs.extend_from_slice(&ep.obs[n * od..(n + 1) * od]);
            rew.push(r);
            disc.push(d);
        }
        Ok(Batch {
            obs: Tensor::from_vec(obs, (batch_size, od), device)?,
            act: Tensor::from_vec(act, (batch_size, ad), device)?,
            rew: Tensor::from_vec(rew, (batch_size, 1), device)?,
            next_obs: Tensor::from_vec(next_obs, (batch_size, od), device)?,
            discount: Tensor::from_vec(disc, (batch_size, 1), device)?,
        })
    }

    /// Transition `t` of stored episode `episode` (0 = oldest) exactly as the
    /// sampler would return it.
    pub fn window(&self, episode: usize, t: usize) -> Transition {
        let (od, ad) = (self.cfg.obs_dim, self.cfg.act_dim);
        let ep = &self.episodes[episode];
        let (rew, discount, n) = self.nstep(ep, t);
        Transition {
            obs: ep.obs[t * od..(t + 1) * od].to_vec(),
            act: ep.act[t * ad..(t + 1) * ad].to_vec(),
            rew,
            discount,
            next_obs: ep.obs[n * od..(n + 1) * od].to_vec(),
        }
    }
}

/// A resume snapshot holds the whole buffer (see [`crate::snapshot`]).
impl Resumable for ReplayBuffer {
    /// Everything the buffer holds, under `{key}/...`: stored episodes, the
    /// unfinished one, the sampling RNG.
    fn save_state(&self, st: &mut State, key: &str) -> anyhow::Result<()> {
        let eps: Vec<&Episode> = self.episodes.iter().chain(self.pending.as_ref()).collect();
        let cat = |f: &dyn Fn(&Episode) -> &[f32]| eps.iter().flat_map(|e| f(e).iter().copied()).collect::<Vec<f32>>();
        st.put(&format!("{key}/obs"), &cat(&|e| &e.obs))?;
        st.put(&format!("{key}/act"), &cat(&|e| &e.act))?;
        st.put(&format!("{key}/rew"), &cat(&|e| &e.rew))?;
        st.put(&format!("{key}/disc"), &cat(&|e| &e.disc))?;
        st.put_meta(
            key,
            &ReplayState {
                lengths: eps.iter().map(|e| e.len()).collect(),
                pending: self.pending.is_some(),
                first: self.starts.front().copied().unwrap_or(self.end),
                rng: crate::seeding::RngState::of(&self.rng),
            },
        )
    }

    fn load_state(&mut self, st: &State, key: &str) -> anyhow::Result<()> {
        let rs: ReplayState = st.meta(key)?;
        let (od, ad) = (self.cfg.obs_dim, self.cfg.act_dim);
        let obs = st.get(&format!("{key}/obs"))?;
        let act = st.get(&format!("{key}/act"))?;
        let rew = st.get(&format!("{key}/rew"))?;
        let disc = st.get(&format!("{key}/disc"))?;
        // Checked arithmetic: the lengths come from a file.
        let total = rs.lengths.iter().try_fold(0usize, |a, &l| a.checked_add(l));
        let sizes =
            total.and_then(|t| Some((t, t.checked_mul(ad)?, t.checked_add(rs.lengths.len())?.checked_mul(od)?)));
        let fits =
            sizes.is_some_and(|(t, ta, to)| rew.len() == t && disc.len() == t && act.len() == ta && obs.len() == to);
        if !fits || (rs.pending && rs.lengths.is_empty()) || rs.first.checked_add(total.unwrap_or(0)).is_none() {
            anyhow::bail!("resume state: replay arrays do not match its {} episodes", rs.lengths.len());
        }
        self.episodes.clear();
        self.starts.clear();
        self.pending = None;
        self.end = rs.first;
        let (mut o, mut t) = (0, 0);
        let n = rs.lengths.len();
        for (k, &len) in rs.lengths.iter().enumerate() {
            let ep = Episode {
                obs: obs[o..o + (len + 1) * od].to_vec(),
                act: act[t * ad..(t + len) * ad].to_vec(),
                rew: rew[t..t + len].to_vec(),
                disc: disc[t..t + len].to_vec(),
            };
            (o, t) = (o + (len + 1) * od, t + len);
            if rs.pending && k + 1 == n {
                self.pending = Some(ep);
            } else {
                // Stored as they were: no eviction on reload.
                self.starts.push_back(self.end);
                self.end += ep.len();
                self.episodes.push_back(ep);
            }
        }
        self.rng = rs.rng.restore()?;
        Ok(())
    }
}
