//! Experience storage: episode-aware n-step replay (off-policy AC) and the
//! PPO rollout with GAE.

pub mod her;
pub mod replay;
pub mod rollout;

pub use replay::{Batch, ReplayBuffer, ReplayConfig, Transition};
pub use rollout::{compute_gae, compute_gae_split, ppo_clip_loss, RolloutBatch, RolloutBuffer, RolloutStep};
