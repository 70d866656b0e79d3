//! Resume snapshots: one file per run, `resume.safetensors`, holding what a
//! killed run needs to continue as if it had never stopped.
//!
//! A [`State`] holds named f32 arrays (network parameters, Adam moments, the
//! replay buffer) and, per part, one YAML value of everything else (counters,
//! RNG positions), stored as a u8 array under [`META_KEY`]. It is written
//! atomically (temporary file + rename), so the file on disk is always one
//! whole snapshot.
//!
//! What goes in is up to the parts: each implements [`Resumable`] in its own
//! module (the agents, the replay buffer, the training env's episode record, an
//! RNG, a loop's counters), and a training loop lists its parts once, by key
//! (`crate::harness::restore`, `save_snapshot`). Plain serde structs are resumable as they
//! are ([`PlainState`]).
//!
//! On resume every CSV is cut back to its length at the snapshot ([`CsvMarks`]):
//! rows written after it, including a half-written last one, are dropped and
//! written again by the resumed run (see [`crate::logging::CsvLog::resume`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{bail, Context, Result};
use candle_core::{DType, Device, Tensor};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::logging::{CsvLog, RunDir};
use crate::nets::{Adam, Params};

/// The resume file inside a run directory.
pub const FILE: &str = "resume.safetensors";
/// Key of the YAML metadata inside the file.
pub const META_KEY: &str = "__meta__";

/// A part of a training run that a snapshot saves and restores exactly.
pub trait Resumable {
    /// Write this part's state into `st` under `key` (arrays `{key}/...`,
    /// metadata `key`).
    fn save_state(&self, st: &mut State, key: &str) -> Result<()>;
    /// Restore what [`Resumable::save_state`] wrote under `key` (same config).
    fn load_state(&mut self, st: &State, key: &str) -> Result<()>;
}

/// A plain serde value (a loop's counters) is saved whole as metadata.
pub trait PlainState: Serialize + DeserializeOwned {}

impl<T: PlainState> Resumable for T {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_meta(key, self)
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        *self = st.meta(key)?;
        Ok(())
    }
}

impl PlainState for CsvMarks {}

/// A snapshot being written or read.
#[derive(Default)]
pub struct State {
    arrays: HashMap<String, Tensor>,
    /// One YAML value per part, by key.
    meta: BTreeMap<String, serde_yaml::Value>,
}

impl State {
    pub fn new() -> Self {
        Self::default()
    }

    /// Store a flat f32 array.
    pub fn put(&mut self, key: &str, data: &[f32]) -> Result<()> {
        let t = Tensor::from_slice(data, data.len(), &Device::Cpu)?;
        self.arrays.insert(key.to_string(), t);
        Ok(())
    }

    /// A flat f32 array stored with [`State::put`].
    pub fn get(&self, key: &str) -> Result<Vec<f32>> {
        let Some(t) = self.arrays.get(key) else { bail!("resume state lacks '{key}'") };
        Ok(t.flatten_all()?.to_vec1::<f32>()?)
    }

    /// Store the parameters of networks under `{key}/{name}/{param}`. The tensors
    /// share the parameters' storage (no copy, as in
    /// [`crate::nets::save_checkpoint`]): save the state before training goes on.
    pub fn put_nets(&mut self, key: &str, nets: &[(&str, &dyn Params)]) {
        for (name, net) in nets {
            for (k, v) in net.named_vars() {
                self.arrays.insert(format!("{key}/{name}/{k}"), v.as_tensor().clone());
            }
        }
    }

    /// Load parameters stored with [`State::put_nets`] into networks of the same shapes.
    pub fn load_nets(&self, key: &str, nets: &[(&str, &dyn Params)]) -> Result<()> {
        for (name, net) in nets {
            for (k, v) in net.named_vars() {
                let key = format!("{key}/{name}/{k}");
                let Some(t) = self.arrays.get(&key) else { bail!("resume state lacks '{key}'") };
                if t.dims() != v.dims() {
                    bail!("resume state '{key}': shape {:?}, network {:?}", t.dims(), v.dims());
                }
                v.set(t)?;
            }
        }
        Ok(())
    }

    /// Store an optimiser's moments under `{key}/m/{i}`, `{key}/v/{i}`; returns
    /// its step counts, which go into the metadata.
    pub fn put_adam(&mut self, key: &str, opt: &Adam) -> Result<Vec<u64>> {
        let (m, v, t) = opt.state();
        for (i, (m, v)) in m.iter().zip(v).enumerate() {
            self.put(&format!("{key}/m/{i}"), m)?;
            self.put(&format!("{key}/v/{i}"), v)?;
        }
        Ok(t.to_vec())
    }

    /// Restore an optimiser saved with [`State::put_adam`].
    pub fn load_adam(&self, key: &str, opt: &mut Adam, steps: &[u64]) -> Result<()> {
        let n = opt.vars().len();
        if steps.len() != n {
            bail!("resume state '{key}': {} step counts for {n} parameters", steps.len());
        }
        let mut m = Vec::with_capacity(n);
        let mut v = Vec::with_capacity(n);
        for i in 0..n {
            m.push(self.get(&format!("{key}/m/{i}"))?);
            v.push(self.get(&format!("{key}/v/{i}"))?);
        }
        opt.set_state(m, v, steps.to_vec())?;
        Ok(())
    }

    /// Store a part's non-array state (counters, RNG positions) under `key`.
    pub fn put_meta<T: Serialize>(&mut self, key: &str, value: &T) -> Result<()> {
        self.meta.insert(key.to_string(), serde_yaml::to_value(value)?);
        Ok(())
    }

    /// The value [`State::put_meta`] stored under `key`, typed.
    pub fn meta<T: DeserializeOwned>(&self, key: &str) -> Result<T> {
        let Some(m) = self.meta.get(key) else { bail!("resume state lacks '{key}'") };
        serde_yaml::from_value(m.clone())
            .with_context(|| format!("resume state '{key}' does not match this version of hammerlab"))
    }

    /// Write atomically (temporary file, then rename over `path`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map = self.arrays.clone();
        let text = serde_yaml::to_string(&self.meta)?;
        let bytes = text.into_bytes();
        let n = bytes.len();
        map.insert(META_KEY.to_string(), Tensor::from_vec(bytes, n, &Device::Cpu)?);
        let tmp = path.with_extension("tmp");
        if let Err(e) = candle_core::safetensors::save(&map, &tmp) {
            // A snapshot that could not be written whole (a full disk) never replaces the last one, nor keeps its space.
            let _ = std::fs::remove_file(&tmp);
            return Err(anyhow::Error::from(e).context(format!("cannot write {}", tmp.display())));
        }
        // On disk before it replaces the old snapshot, and the rename on disk
        // too, so that a power cut leaves one whole snapshot or the other.
        crate::base::durable::replace_with(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }

    /// Read a file written by [`State::save`]; `None` if there is none.
    pub fn load(path: &Path) -> Result<Option<Self>> {
        if !path.exists() {
            return Ok(None);
        }
        let mut arrays = candle_core::safetensors::load(path, &Device::Cpu)
            .with_context(|| format!("cannot read resume state {}", path.display()))?;
        let meta = arrays.remove(META_KEY).with_context(|| format!("{} has no metadata", path.display()))?;
        if meta.dtype() != DType::U8 {
            bail!("{}: metadata is not text", path.display());
        }
        let text = String::from_utf8(meta.to_vec1::<u8>()?).context("resume metadata is not UTF-8")?;
        let meta = serde_yaml::from_str(&text)
            .with_context(|| format!("{}: metadata is not what this version of hammerlab writes", path.display()))?;
        Ok(Some(State { arrays, meta }))
    }
}

/// Byte lengths of a run's CSV logs at a snapshot, by file name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CsvMarks(pub BTreeMap<String, u64>);

impl CsvMarks {
    /// The logs' current lengths, after syncing them to disk (a snapshot
    /// must never mark bytes a power cut could lose).
    pub fn of(logs: &[&CsvLog]) -> Result<Self> {
        let mut marks = BTreeMap::new();
        for l in logs {
            l.sync()?;
            let name = l.path().file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            marks.insert(name, l.bytes());
        }
        Ok(CsvMarks(marks))
    }

    /// Reopen the run's log `name` cut back to its mark, or create it when there is no snapshot.
    pub fn open(marks: Option<&CsvMarks>, run: &mut RunDir, name: &str, columns: &[&'static str]) -> Result<CsvLog> {
        match marks {
            None => run.csv(name, columns),
            Some(m) => {
                let Some(&len) = m.0.get(name) else { bail!("resume state has no length for {name}") };
                run.csv_resumed(name, columns, len, &m.0)
            }
        }
    }
}

/// A snapshot is only written before a run's last step; one at or past it is not this run's.
pub fn ensure_before_end(step: u64, total_steps: u64) -> Result<()> {
    if step >= total_steps {
        bail!("resume state is at step {step}, past this run's {total_steps} steps");
    }
    Ok(())
}
