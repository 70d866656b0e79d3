//! The demos a hammer job learns from, and behaviour-cloning pretraining.

use crate::buffers::replay::{ReplayBuffer, ReplayConfig};
use crate::logging::{check_interrupt, CsvLog, Progress};
use crate::base::npz::Demo;
use crate::snapshot::{Resumable, State};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

use super::logs::PretrainRow;

/// The `demo_*.npz` files of a folder, loaded.
pub struct Demos {
    pub dir: PathBuf,
    pub demos: Vec<Demo>,
    /// Of names and contents: a resume refuses other demos.
    fingerprint: String,
}

impl Demos {
    /// Load the folder `dir` (relative paths as [`crate::sim::resolve_path`] finds them).
    pub fn load(dir: &str) -> Result<Self> {
        let dir = crate::sim::resolve_path(Path::new(dir));
        let demos = crate::base::npz::load_demos(&dir)?;
        if demos.is_empty() {
            bail!("no demo_*.npz files in {} (run `hammerlab demos`)", dir.display());
        }
        let fingerprint = fingerprint(&dir)?;
        Ok(Demos { dir, demos, fingerprint })
    }

    /// Every (s, a) pair, as row-major observations `[n, 39]` and actions `[n, 4]`.
    pub fn pairs(&self) -> (Vec<f32>, Vec<f32>) {
        let (mut obs, mut act) = (Vec::new(), Vec::new());
        for (o, a) in self.demos.iter().flat_map(|d| d.transitions()) {
            obs.extend_from_slice(&o);
            act.extend_from_slice(&a);
        }
        (obs, act)
    }

    /// A replay buffer holding the demos: a demo of L rows (course layout, see
    /// [`Demo`]) is an episode of L − 1 transitions, observations rows 0..L,
    /// actions and rewards rows 1..L.
    pub fn replay_buffer(&self, cfg: ReplayConfig) -> Result<ReplayBuffer> {
        let mut buf = ReplayBuffer::new(cfg);
        for d in self.demos.iter().filter(|d| d.len() >= 2) {
            buf.add_episode(&d.obs, &d.act[1..], &d.rew[1..], &d.discount[1..])?;
        }
        Ok(buf)
    }
}

/// A snapshot records which demos the run learnt from.
impl Resumable for Demos {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_meta(key, &self.fingerprint)
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        if st.meta::<String>(key)? != self.fingerprint {
            bail!("the demos in {} changed since the snapshot; cannot resume exactly", self.dir.display());
        }
        Ok(())
    }
}

/// A digest (FNV-1a, 64 bits) of the `demo_*.npz` files in `dir`, names and
/// contents in name order.
pub fn fingerprint(dir: &Path) -> Result<String> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read demos folder {}", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("demo_") && n.ends_with(".npz"))
        })
        .collect();
    files.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for f in &files {
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let bytes = std::fs::read(f).with_context(|| format!("cannot read {}", f.display()))?;
        for b in name.bytes().chain([0u8]).chain(bytes) {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    Ok(format!("{h:016x}"))
}

/// `steps` BC steps (`bc_step` does one and returns its loss), with a
/// `pretrain.csv` row every 100 steps and at the last, and a progress bar.
pub fn pretrain(steps: usize, log: &mut CsvLog, mut bc_step: impl FnMut() -> Result<f64>) -> Result<()> {
    if steps == 0 {
        return Ok(());
    }
    let mut bar = Progress::new("bc pretrain", steps as u64, "steps");
    for i in 0..steps {
        check_interrupt()?;
        let loss = bc_step()?;
        if i % 100 == 0 || i + 1 == steps {
            log.write(&PretrainRow { frame: 0, step: i as u64, bc_loss: loss })?;
            bar.set(i as u64 + 1);
            bar.message(format!("bc_loss {loss:.3}"));
        }
    }
    bar.finish();
    Ok(())
}
