//! Exact resume: what a killed run needs to continue as if it had never
//! stopped, in one file per run, `resume.safetensors`.
//!
//! A [`State`] holds named f32 arrays (network parameters, Adam moments, the
//! replay buffer) and one YAML document of everything else (counters, RNG
//! states, byte lengths of the CSV logs), stored as a u8 array under
//! [`META_KEY`]. It is written atomically (temporary file + rename, see
//! [`crate::nets::save_checkpoint`]), so the file on disk is always one whole
//! snapshot.
//!
//! The training env is not snapshotted field by field: an [`EpisodeTape`]
//! keeps the env's RNG as it was before the current episode's reset and the
//! actions taken since. MuJoCo is deterministic, so resetting an env with
//! that RNG and replaying the actions rebuilds the same simulator state bit
//! for bit, mid-episode included.
//!
//! On resume every CSV is cut back to its length at the snapshot (rows written
//! after it, including a half-written last one, are dropped and written again
//! by the resumed run): see [`crate::logging::CsvLog::resume`].

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{bail, Context, Result};
use candle_core::{DType, Device, Tensor};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::envs::hammer::HammerEnv;
use crate::logging::CsvLog;
use crate::nets::{Adam, Params};

/// The resume file inside a run directory.
pub const FILE: &str = "resume.safetensors";
/// Key of the YAML metadata inside the file.
pub const META_KEY: &str = "__meta__";

/// A snapshot being written or read.
#[derive(Default)]
pub struct State {
    arrays: HashMap<String, Tensor>,
    meta: Option<serde_yaml::Value>,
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

    /// Store the parameters of networks under `{name}/{param}`. The tensors
    /// share the parameters' storage (no copy, as in
    /// [`crate::nets::save_checkpoint`]): save the state before training goes on.
    pub fn put_nets(&mut self, nets: &[(&str, &dyn Params)]) {
        for (name, net) in nets {
            for (k, v) in net.named_vars() {
                self.arrays.insert(format!("{name}/{k}"), v.as_tensor().clone());
            }
        }
    }

    /// Load parameters stored with [`State::put_nets`] into networks of the same shapes.
    pub fn load_nets(&self, nets: &[(&str, &dyn Params)]) -> Result<()> {
        for (name, net) in nets {
            for (k, v) in net.named_vars() {
                let key = format!("{name}/{k}");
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

    /// Set the metadata document.
    pub fn set_meta<T: Serialize>(&mut self, meta: &T) -> Result<()> {
        self.meta = Some(serde_yaml::to_value(meta)?);
        Ok(())
    }

    /// The metadata document, typed.
    pub fn meta<T: DeserializeOwned>(&self) -> Result<T> {
        let Some(m) = &self.meta else { bail!("resume state has no metadata") };
        serde_yaml::from_value(m.clone()).context("resume state metadata does not match this version of hammerlab")
    }

    /// Write atomically (temporary file, then rename over `path`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map = self.arrays.clone();
        let text = serde_yaml::to_string(self.meta.as_ref().context("resume state without metadata")?)?;
        let bytes = text.into_bytes();
        let n = bytes.len();
        map.insert(META_KEY.to_string(), Tensor::from_vec(bytes, n, &Device::Cpu)?);
        let tmp = path.with_extension("tmp");
        candle_core::safetensors::save(&map, &tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
        // On disk before it replaces the old snapshot, and the rename on disk
        // too, so that a power cut leaves one whole snapshot or the other.
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("cannot sync {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::File::open(dir)
                .and_then(|f| f.sync_all())
                .with_context(|| format!("cannot sync {}", dir.display()))?;
        }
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
        let meta = serde_yaml::from_str(&text).context("resume metadata is not YAML")?;
        Ok(Some(State { arrays, meta: Some(meta) }))
    }
}

/// The snapshot of `run` with its metadata, when the run was started with
/// `resume=true` and has one. The arrays are dropped once the caller has
/// restored from them.
pub fn load<T: DeserializeOwned>(run: &crate::logging::RunDir) -> Result<Option<(State, T)>> {
    if !run.resume {
        return Ok(None);
    }
    let Some(st) = State::load(&run.file(FILE))? else { return Ok(None) };
    let meta = st.meta()?;
    Ok(Some((st, meta)))
}

/// A snapshot is only written before a run's last step; one at or past it is not this run's.
pub fn ensure_before_end(step: u64, total_steps: u64) -> Result<()> {
    if step >= total_steps {
        bail!("resume state is at step {step}, past this run's {total_steps} steps");
    }
    Ok(())
}

/// A ChaCha8 generator's exact position: seed, stream and word offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte seed, hex.
    pub seed: String,
    pub stream: u64,
    /// Offset in 32-bit words from the start of the stream (a u128, in decimal).
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let seed = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        RngState { seed, stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        if self.seed.len() != 64 || !self.seed.is_ascii() {
            bail!("resume state: RNG seed '{}' is not 64 hex digits", self.seed);
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * i..2 * i + 2], 16).context("resume state: RNG seed is not hex")?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse::<u128>().context("resume state: bad RNG word position")?);
        Ok(rng)
    }
}

/// The current training episode as a replayable record: the env's RNG before
/// its reset and every action since.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTape {
    pub rng_before_reset: RngState,
    /// Actions of this episode, flattened (`len × act_dim`).
    pub actions: Vec<f32>,
    /// In a snapshot: the observation the actions lead to, checked on replay
    /// (a changed scene, MuJoCo build or CPU would not replay to it).
    #[serde(default)]
    pub obs: Vec<f32>,
}

impl EpisodeTape {
    /// Reset `env`, remembering its RNG first.
    pub fn reset(env: &mut HammerEnv) -> Result<(Self, [f32; 39])> {
        let tape = EpisodeTape { rng_before_reset: RngState::of(env.rng()), actions: Vec::new(), obs: Vec::new() };
        let obs = env.reset()?;
        Ok((tape, obs))
    }

    /// The tape for a snapshot, with `obs`, the env's current observation.
    pub fn snapshot(&self, obs: &[f32]) -> Self {
        EpisodeTape { obs: obs.to_vec(), ..self.clone() }
    }

    /// Record an action that was just stepped.
    pub fn record(&mut self, action: &[f32]) {
        self.actions.extend_from_slice(action);
    }

    /// Bring a fresh `env` to where the taped episode stands; returns the
    /// current observation.
    pub fn replay(&self, env: &mut HammerEnv) -> Result<[f32; 39]> {
        if !self.actions.len().is_multiple_of(HammerEnv::ACT_DIM) {
            bail!("resume state: {} taped action values, not whole actions", self.actions.len());
        }
        env.set_rng(self.rng_before_reset.restore()?);
        let mut obs = env.reset()?;
        for a in self.actions.chunks_exact(HammerEnv::ACT_DIM) {
            let out = env.step(&[a[0], a[1], a[2], a[3]])?;
            if out.done {
                bail!("resume state: the taped episode ends before its last action");
            }
            obs = out.obs;
        }
        if !self.obs.is_empty() && self.obs != obs {
            bail!(
                "resume state: replaying the current episode does not reach the saved observation \
                 (scene, MuJoCo or CPU changed since the snapshot?); cannot resume exactly"
            );
        }
        Ok(obs)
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

    /// Reopen `name` in `dir` cut back to its mark, or create it when there is no snapshot.
    pub fn open(marks: Option<&CsvMarks>, dir: &Path, name: &str, columns: &[&'static str]) -> Result<CsvLog> {
        match marks {
            None => CsvLog::create(dir.join(name), columns),
            Some(m) => {
                let Some(&len) = m.0.get(name) else { bail!("resume state has no length for {name}") };
                CsvLog::resume(dir.join(name), columns, len)
            }
        }
    }
}

/// A digest (FNV-1a, 64 bits) of the `demo_*.npz` files in `dir`, names and
/// contents in name order: a snapshot records it so that a resume with other
/// demos is refused.
pub fn fingerprint_demos(dir: &Path) -> Result<String> {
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

/// Testing aid for resume: with `HAMMERLAB_STALL_AT_FRAME=F` set, a training
/// loop that reaches frame F stops there (saying so on stderr) until it is
/// killed, so that a test can SIGKILL it at a known point between snapshots.
pub fn stall_hook(frame: u64) {
    static AT: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    let at = *AT.get_or_init(|| std::env::var("HAMMERLAB_STALL_AT_FRAME").ok().and_then(|v| v.parse().ok()));
    if at == Some(frame) {
        eprintln!("hammerlab: HAMMERLAB_STALL_AT_FRAME={frame} reached; waiting to be killed");
        while !crate::logging::interrupted() {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}
