//! Networks for the CS224R agents: MLP, LayerNorm, TruncatedNormal, actor,
//! critic ensemble, value net, EMA targets, Adam, safetensors checkpoints.
//!
//! All f32 on `Device::Cpu`. Every random draw comes from a caller's seeded RNG.
//! Parameters are candle `Var`s; optimisers and EMA update them in place.
//!
//! Threads (candle 0.11, measured in `bench/README.md`):
//! * `RAYON_NUM_THREADS` — read by candle on *every* matmul and by
//!   `fused::linear` (via `candle_core::utils::get_num_threads`): > 1 makes gemm
//!   split each matmul over the global rayon pool, which is slower at batch 256 ×
//!   hidden 256 and at batch 1. Set it to 1.
//! * `CANDLE_NUM_THREADS` (falls back to `RAYON_NUM_THREADS`) — size of candle's
//!   barrier pool for element-wise ops of ≥ 64 Ki elements (a 256 × 256 tensor is
//!   exactly that); read once. Set it to 1.
//! * [`join`] — the one place the learner uses a second core: a dedicated warm
//!   2-thread pool for splitting the critic ensemble.
//!
//! The default for both variables is the number of physical cores (2 here).

pub mod actor;
pub mod critic;
pub mod ddpg;
pub mod dist;
pub mod ema;
pub mod ensemble;
pub mod fused;
pub mod layernorm;
pub mod linear;
pub mod mlp;
pub mod normalizer;
pub mod optim;
pub mod reference;
pub mod tape;

pub use actor::{Actor, ActorConfig, StdBounds, StdMode};
pub use critic::{CriticConfig, CriticEnsemble, ValueNet};
pub use dist::{Std, TruncatedNormal};
pub use ema::{hard_update, soft_update};
pub use linear::Grad;
pub use optim::{clip_grad_norm, grad_norm, Adam, AdamConfig, GradSum};
pub use reference::Backward;

use std::collections::HashMap;
use std::path::Path;

use candle_core::{bail, CpuStorage, Device, Result, Storage, Tensor, Var};

/// Adds `x` to the running sum `total` (`x` itself when nothing is summed
/// yet): the losses of several members or terms, added in order.
pub fn add_to(total: &mut Option<Tensor>, x: Tensor) -> Result<()> {
    *total = Some(match total.take() {
        None => x,
        Some(t) => (t + x)?,
    });
    Ok(())
}

/// A network's parameters, in a fixed order, with names used only for checkpoints.
pub trait Params {
    fn named_vars(&self) -> Vec<(String, Var)>;

    fn vars(&self) -> Vec<Var> {
        self.named_vars().into_iter().map(|(_, v)| v).collect()
    }

    fn num_params(&self) -> usize {
        self.vars().iter().map(|v| v.elem_count()).sum()
    }
}

/// An agent's named networks, saved and loaded together as one checkpoint file.
pub trait Checkpoint {
    /// The networks by name (the file's key prefixes).
    fn nets(&self) -> Vec<(&'static str, &dyn Params)>;

    /// Save the networks (atomically, see [`save_checkpoint`]).
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        save_checkpoint(path, &self.nets()).with_context(|| format!("cannot write checkpoint {}", path.display()))
    }

    /// Load networks saved by [`Checkpoint::save`] into these (same shapes).
    fn load(&self, path: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        load_checkpoint(path, &self.nets()).with_context(|| format!("cannot load checkpoint {}", path.display()))
    }
}

/// Save several networks into one safetensors file, each under `{name}/`
/// (atomically and durably, see [`crate::base::durable`]).
pub fn save_checkpoint(path: impl AsRef<Path>, nets: &[(&str, &dyn Params)]) -> Result<()> {
    let mut map: HashMap<String, Tensor> = HashMap::new();
    for (name, net) in nets {
        for (k, v) in net.named_vars() {
            map.insert(format!("{name}/{k}"), v.as_tensor().clone());
        }
    }
    save_tensors(path, &map)
}

/// Save named tensors into one safetensors file (atomically and durably).
pub fn save_tensors(path: impl AsRef<Path>, map: &HashMap<String, Tensor>) -> Result<()> {
    // Written beside the target, synced, then renamed over it: a crash or a
    // full disk never leaves a half-written checkpoint in place.
    let path = path.as_ref();
    let tmp = path.with_extension("tmp");
    if let Err(e) = candle_core::safetensors::save(map, &tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    crate::base::durable::replace_with(&tmp, path)?;
    Ok(())
}

/// Load networks saved by [`save_checkpoint`] into existing ones (same configs):
/// every parameter must be present with the same shape.
pub fn load_checkpoint(path: impl AsRef<Path>, nets: &[(&str, &dyn Params)]) -> Result<()> {
    let map = candle_core::safetensors::load(path, &Device::Cpu)?;
    for (name, net) in nets {
        for (k, v) in net.named_vars() {
            let key = format!("{name}/{k}");
            // Plain messages (no captured backtrace): these reach the user as one line.
            let Some(t) = map.get(&key) else { return Err(candle_core::Error::Msg(format!("checkpoint lacks {key}"))) };
            if t.dims() != v.dims() {
                let msg = format!("checkpoint {key}: shape {:?}, network {:?}", t.dims(), v.dims());
                return Err(candle_core::Error::Msg(msg));
            }
            v.set(t)?;
        }
    }
    Ok(())
}

/// The contiguous f32 data of a CPU storage (custom ops' operands); `what`
/// names the tensor in the error.
pub(crate) fn f32_ref<'a>(storage: &'a CpuStorage, layout: &candle_core::Layout, what: &str) -> Result<&'a [f32]> {
    let Some((start, end)) = layout.contiguous_offsets() else { bail!("{what} not contiguous") };
    let CpuStorage::F32(v) = storage else { bail!("{what} not f32") };
    Ok(&v[start..end])
}

/// [`f32_ref`], mutable (in-place ops).
pub(crate) fn f32_mut<'a>(
    storage: &'a mut CpuStorage,
    layout: &candle_core::Layout,
    what: &str,
) -> Result<&'a mut [f32]> {
    let Some((start, end)) = layout.contiguous_offsets() else { bail!("{what} not contiguous") };
    let CpuStorage::F32(v) = storage else { bail!("{what} not f32") };
    Ok(&mut v[start..end])
}

/// [`f32_ref`] of a tensor's storage, which must be on the CPU.
pub(crate) fn f32_of<'a>(storage: &'a Storage, layout: &candle_core::Layout, what: &str) -> Result<&'a [f32]> {
    let Storage::Cpu(s) = storage else { bail!("{what} not on the CPU") };
    f32_ref(s, layout, what)
}

/// Run `f` on the contiguous f32 data of `t` (CPU only).
pub(crate) fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let (storage, layout) = t.storage_and_layout();
    Ok(f(f32_of(&storage, layout, "tensor")?))
}

/// Run `a` (here) and `b` (on a helper thread) at once, on a pool of two
/// kept warm between calls (`workers::Workers`): the learner uses it to split
/// the critic ensemble over both cores. Inside one of its own jobs it runs
/// the two in turn.
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    static POOL: std::sync::OnceLock<crate::base::workers::Workers> = std::sync::OnceLock::new();
    let pool = POOL.get_or_init(|| crate::base::workers::Workers::named(2, "learner").expect("two learner threads"));
    pool.join(a, b)
}
