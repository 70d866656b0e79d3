//! TensorBoard event files beside the CSVs: every number a run's CSV logs
//! write also goes, as a scalar, into one `events.out.tfevents.*` file in the
//! run directory, so `tensorboard --logdir results/...` shows runs and sweeps
//! while they train.
//!
//! The format is written here rather than with a crate: an event file is a
//! sequence of records (u64 length, masked CRC-32C of the length, the bytes,
//! masked CRC-32C of the bytes), each an `Event` protocol buffer, and the few
//! message fields a scalar, a text summary and the file version need are
//! encoded by hand below. The crates made for it (`tboard`, `tensorboard-rs`)
//! bring a protobuf runtime and, for `tboard`, `prost-build` with a `protoc`
//! binary at build time; neither can continue a file from a byte mark, which
//! resume needs.
//!
//! - Tags: `<csv name>/<column>` (`eval/episode_success`, `train/episode_reward`,
//!   `learner/critic_loss`, `ppo/reverse_kl`) for every number. A label column
//!   ([`LABELS`]) names a series instead: `eval/policy=greedy/episode_reward`
//!   (A2C), `eval/scenario=2/episode_reward` (gridworld). Other text cells
//!   (an outcome, a trajectory) are not scalars and stay in the CSV only.
//! - Step: the row's `frame` (the first integer column where a log has no
//!   `frame`, e.g. policy iteration's `iteration`; `step` for the logs in
//!   [`STEP_BY_STEP`], whose rows all precede training at frame 0: BC
//!   pretraining). Rows of one evaluation's episodes share its frame. Empty
//!   and non-finite cells are left out, as the CSV leaves them empty.
//! - A run that starts over removes the event files already in its directory
//!   (its CSVs are recreated too); a resumed one keeps only the marked file.
//! - The resolved config is a text summary `config` at step 0; every MP4 a run
//!   writes is a text summary `videos` naming its path, at the step of the row
//!   logged just before it.
//! - Resume: the event file's length is one of the snapshot's CSV marks; a
//!   resumed run cuts the file back to it and appends, so no step is written
//!   twice.
//! - Rows are buffered per row and flushed with the CSV row; the file is
//!   fsynced whenever the CSVs are (snapshots).
//!
//! Jobs do nothing for it: [`attach`] (from `launch::execute`) enables a run
//! directory, and every [`super::CsvLog`] opened in it writes here.

use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Logs (by file stem) whose TensorBoard step is their `step` column: every
/// row of `pretrain.csv` is at frame 0.
pub const STEP_BY_STEP: &[&str] = &["pretrain"];

/// Columns whose value names a series rather than being one.
pub const LABELS: &[&str] = &["policy", "scenario", "state", "action"];

/// The start of every event file's name (TensorBoard finds files by `tfevents`).
pub const PREFIX: &str = "events.out.tfevents.";

// ---------------------------------------------------------------- CRC-32C

const fn crc32c_table() -> [u32; 256] {
    // Castagnoli polynomial, reflected.
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0x82F6_3B78 } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static CRC_TABLE: [u32; 256] = crc32c_table();

/// CRC-32C (Castagnoli) of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c = CRC_TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

/// The masked CRC TFRecord stores (a CRC of data that holds CRCs is weak otherwise).
pub fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xA282_EAD8)
}

/// One TFRecord: length, its masked CRC, the bytes, their masked CRC.
fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

// ---------------------------------------------------------------- protobuf

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, (u64::from(field) << 3) | u64::from(wire));
}

fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    key(out, field, 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// An `Event` with its wall time and step, and `body` (already encoded fields).
fn event(wall_time: f64, step: i64, body: &[u8]) -> Vec<u8> {
    let mut e = Vec::with_capacity(body.len() + 16);
    key(&mut e, 1, 1); // wall_time: double
    e.extend_from_slice(&wall_time.to_le_bytes());
    key(&mut e, 2, 0); // step: int64
    varint(&mut e, step as u64);
    e.extend_from_slice(body);
    e
}

/// `Summary.Value { tag, simple_value }`.
fn scalar_value(tag: &str, v: f32) -> Vec<u8> {
    let mut val = Vec::with_capacity(tag.len() + 8);
    bytes_field(&mut val, 1, tag.as_bytes());
    key(&mut val, 2, 5); // simple_value: float
    val.extend_from_slice(&v.to_le_bytes());
    val
}

/// `Summary.Value { tag, metadata { plugin_data { plugin_name: "text" } }, tensor: DT_STRING scalar }`.
fn text_value(tag: &str, text: &str) -> Vec<u8> {
    let mut plugin = Vec::new();
    bytes_field(&mut plugin, 1, b"text");
    let mut meta = Vec::new();
    bytes_field(&mut meta, 1, &plugin);
    let mut tensor = Vec::new();
    key(&mut tensor, 1, 0); // dtype
    varint(&mut tensor, 7); // DT_STRING
    bytes_field(&mut tensor, 2, &[]); // tensor_shape: a scalar
    bytes_field(&mut tensor, 8, text.as_bytes()); // string_val
    let mut val = Vec::new();
    bytes_field(&mut val, 1, tag.as_bytes());
    bytes_field(&mut val, 9, &meta);
    bytes_field(&mut val, 8, &tensor);
    val
}

fn summary_event(wall_time: f64, step: i64, values: &[Vec<u8>]) -> Vec<u8> {
    let mut summary = Vec::new();
    for v in values {
        bytes_field(&mut summary, 1, v);
    }
    let mut body = Vec::new();
    bytes_field(&mut body, 5, &summary);
    event(wall_time, step, &body)
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

// ---------------------------------------------------------------- writer

/// One event file being written.
pub struct EventFile {
    path: PathBuf,
    out: BufWriter<File>,
    bytes: u64,
    /// Step of the last scalar row (a video's text summary goes there).
    last_step: i64,
}

impl EventFile {
    /// Start a new event file in `dir` (its first record: the file version).
    pub fn create(dir: &Path) -> Result<Self> {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .ok()
            .filter(|h| !h.is_empty() && !h.contains('/'))
            .unwrap_or_else(|| "localhost".into());
        let secs = now() as u64;
        let mut path = dir.join(format!("{PREFIX}{secs}.{host}.{}", std::process::id()));
        let mut k = 1;
        while path.exists() {
            path = dir.join(format!("{PREFIX}{secs}.{host}.{}.{k}", std::process::id()));
            k += 1;
        }
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut ev = EventFile { path, out: BufWriter::new(file), bytes: 0, last_step: 0 };
        let mut body = Vec::new();
        bytes_field(&mut body, 3, b"brain.Event:2"); // file_version
        ev.put(&event(now(), 0, &body))?;
        ev.flush()?;
        Ok(ev)
    }

    /// Reopen `path` to continue it after its first `bytes` bytes (a length
    /// [`EventFile::bytes`] returned); what follows is cut off.
    pub fn resume(path: &Path, bytes: u64) -> Result<Self> {
        let mut last_step = 0;
        let (file, _) = crate::base::durable::reopen_at_mark(path, bytes, |kept| {
            let events = parse(kept).context("not an event file up to the resume point")?;
            last_step = events.last().map_or(0, |e| e.step);
            Ok(())
        })?;
        Ok(EventFile { path: path.to_path_buf(), out: BufWriter::new(file), bytes, last_step })
    }

    fn put(&mut self, event: &[u8]) -> Result<()> {
        let rec = record(event);
        self.out.write_all(&rec).with_context(|| format!("cannot write {}", self.path.display()))?;
        self.bytes += rec.len() as u64;
        Ok(())
    }

    /// Scalars at one step, as one event.
    pub fn scalars(&mut self, step: i64, values: &[(String, f32)]) -> Result<()> {
        if values.is_empty() {
            return Ok(());
        }
        let vals: Vec<Vec<u8>> = values.iter().map(|(t, v)| scalar_value(t, *v)).collect();
        self.put(&summary_event(now(), step, &vals))?;
        self.last_step = step;
        Ok(())
    }

    /// A text summary (markdown) at `step`, or at the last row's step.
    pub fn text(&mut self, step: Option<i64>, tag: &str, text: &str) -> Result<()> {
        let step = step.unwrap_or(self.last_step);
        self.put(&summary_event(now(), step, &[text_value(tag, text)]))
    }

    pub fn flush(&mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flush and fsync.
    pub fn sync(&mut self) -> Result<()> {
        self.flush()?;
        self.out.get_ref().sync_data().with_context(|| format!("cannot sync {}", self.path.display()))
    }

    /// Bytes in the file so far (everything written is flushed by [`EventFile::flush`]).
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's name (its key among the snapshot's marks).
    pub fn name(&self) -> String {
        self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }
}

// ---------------------------------------------------------------- reader

/// One event read back: its step, wall time and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub wall_time: f64,
    pub step: i64,
    pub file_version: Option<String>,
    pub scalars: Vec<(String, f32)>,
    /// Text summaries (tag, text).
    pub texts: Vec<(String, String)>,
}

struct Pb<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Pb<'a> {
    fn varint(&mut self) -> Result<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let Some(&b) = self.buf.get(self.pos) else { bail!("truncated varint") };
            self.pos += 1;
            v |= u64::from(b & 0x7F) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        bail!("varint too long")
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len()).context("truncated field")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// The next (field, wire type, payload) of a message; a varint's payload is its value's bytes.
    fn next(&mut self) -> Result<Option<(u64, Field<'a>)>> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let k = self.varint()?;
        let f = match k & 7 {
            0 => Field::Varint(self.varint()?),
            1 => Field::Fixed64(self.take(8)?.try_into().expect("8 bytes")),
            2 => {
                let n = self.varint()? as usize;
                Field::Bytes(self.take(n)?)
            }
            5 => Field::Fixed32(self.take(4)?.try_into().expect("4 bytes")),
            w => bail!("unsupported wire type {w}"),
        };
        Ok(Some((k >> 3, f)))
    }
}

enum Field<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    Fixed32([u8; 4]),
    Bytes(&'a [u8]),
}

fn message(buf: &[u8]) -> Pb<'_> {
    Pb { buf, pos: 0 }
}

fn parse_value(buf: &[u8], ev: &mut Event) -> Result<()> {
    let (mut tag, mut scalar, mut text) = (String::new(), None, None);
    let mut m = message(buf);
    while let Some((f, v)) = m.next()? {
        match (f, v) {
            (1, Field::Bytes(b)) => tag = String::from_utf8_lossy(b).into_owned(),
            (2, Field::Fixed32(b)) => scalar = Some(f32::from_le_bytes(b)),
            (8, Field::Bytes(t)) => {
                let mut tm = message(t);
                while let Some((tf, tv)) = tm.next()? {
                    if let (8, Field::Bytes(s)) = (tf, tv) {
                        text = Some(String::from_utf8_lossy(s).into_owned());
                    }
                }
            }
            _ => {}
        }
    }
    if let Some(v) = scalar {
        ev.scalars.push((tag, v));
    } else if let Some(t) = text {
        ev.texts.push((tag, t));
    }
    Ok(())
}

fn parse_event(buf: &[u8]) -> Result<Event> {
    let mut ev = Event { wall_time: 0.0, step: 0, file_version: None, scalars: vec![], texts: vec![] };
    let mut m = message(buf);
    while let Some((f, v)) = m.next()? {
        match (f, v) {
            (1, Field::Fixed64(b)) => ev.wall_time = f64::from_le_bytes(b),
            (2, Field::Varint(s)) => ev.step = s as i64,
            (3, Field::Bytes(b)) => ev.file_version = Some(String::from_utf8_lossy(b).into_owned()),
            (5, Field::Bytes(s)) => {
                let mut sm = message(s);
                while let Some((sf, sv)) = sm.next()? {
                    if let (1, Field::Bytes(val)) = (sf, sv) {
                        parse_value(val, &mut ev)?;
                    }
                }
            }
            _ => {}
        }
    }
    Ok(ev)
}

/// The events of an event file's bytes, every record's CRCs checked.
pub fn parse(data: &[u8]) -> Result<Vec<Event>> {
    let mut out = Vec::new();
    let mut pos = 0usize;
    while pos < data.len() {
        let Some(head) = data.get(pos..pos + 12) else { bail!("a record header cut at byte {pos}") };
        let len_bytes: [u8; 8] = head[..8].try_into().expect("8 bytes");
        if masked_crc(&len_bytes) != u32::from_le_bytes(head[8..12].try_into().expect("4 bytes")) {
            bail!("bad length CRC at byte {pos}");
        }
        let len = u64::from_le_bytes(len_bytes) as usize;
        let start = pos + 12;
        let Some(body) = data.get(start..start + len) else { bail!("a record cut at byte {pos}") };
        let Some(crc) = data.get(start + len..start + len + 4) else { bail!("a record's CRC cut at byte {pos}") };
        if masked_crc(body) != u32::from_le_bytes(crc.try_into().expect("4 bytes")) {
            bail!("bad data CRC at byte {pos}");
        }
        out.push(parse_event(body)?);
        pos = start + len + 4;
    }
    Ok(out)
}

/// The event files in `dir`, in name order (the order TensorBoard reads them).
pub fn event_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with(PREFIX)))
        .collect();
    files.sort();
    Ok(files)
}

/// The events of every event file in `dir`, files in name order.
pub fn read_dir(dir: &Path) -> Result<Vec<Event>> {
    let files = event_files(dir).with_context(|| format!("cannot list {}", dir.display()))?;
    let mut out = Vec::new();
    for f in files {
        let data = std::fs::read(&f).with_context(|| format!("cannot read {}", f.display()))?;
        out.extend(parse(&data).with_context(|| f.display().to_string())?);
    }
    Ok(out)
}

// ---------------------------------------------------------------- the runs that write

/// A run directory's event file, shared by the CSV logs in it.
pub type Sink = Arc<Mutex<EventFile>>;

/// A run's TensorBoard output, owned by its [`super::RunDir`] (which hands the
/// event file to each CSV log it opens): the resolved config goes in first as
/// text; the file is started at the first log the run opens.
pub struct Board {
    dir: PathBuf,
    config_yaml: String,
    file: Option<Sink>,
}

impl Board {
    /// Event files for the run in `dir`; its resolved config goes in as text.
    pub fn new(dir: &Path, config_yaml: &str) -> Self {
        Board { dir: dir.to_path_buf(), config_yaml: config_yaml.into(), file: None }
    }

    /// The event file, started now if the run has none yet.
    pub fn sink(&mut self) -> Result<Sink> {
        match &self.file {
            Some(s) => Ok(s.clone()),
            None => self.start(None),
        }
    }

    /// Open the event file at a snapshot's marks (before the CSVs reopen):
    /// the marked file cut back to its length, or a new file when the
    /// snapshot marks none (taken with event files off, or before they existed).
    pub fn resume(&mut self, marks: &BTreeMap<String, u64>) -> Result<()> {
        if self.file.is_some() {
            return Ok(());
        }
        // A marked file the user deleted: start a new one (TensorBoard then shows the resumed part only).
        let marked = marks.iter().find(|(k, _)| k.starts_with(PREFIX) && self.dir.join(k).is_file());
        self.start(marked.map(|(k, &v)| (k.as_str(), v)))?;
        Ok(())
    }

    /// The event file's name and length after an fsync, for a snapshot's marks.
    pub fn mark(&self) -> Result<Option<(String, u64)>> {
        let Some(sink) = &self.file else { return Ok(None) };
        let mut f = sink.lock().expect("event file");
        f.sync()?;
        Ok(Some((f.name(), f.bytes())))
    }

    /// A text summary `tag` naming `path` (a file inside the run, as a video
    /// in `RUN/videos/`) relative to the run, at the last row's step.
    pub fn note_file(&mut self, tag: &str, path: &Path) -> Result<()> {
        let Ok(rel) = path.strip_prefix(&self.dir) else { return Ok(()) };
        let rel = rel.display().to_string();
        let sink = self.sink()?;
        let mut f = sink.lock().expect("event file");
        f.text(None, tag, &rel)?;
        f.flush()
    }

    /// The run is over: its event file is flushed, fsynced and closed.
    pub fn close(self) -> Result<()> {
        if let Some(sink) = self.file {
            sink.lock().expect("event file").sync()?;
        }
        Ok(())
    }

    /// Remove the event files in the run but `keep`: a run that starts over
    /// (its CSVs recreated) or continues one marked file leaves no older steps behind.
    fn remove_others(&self, keep: Option<&str>) -> Result<()> {
        for f in event_files(&self.dir).unwrap_or_default() {
            if f.file_name().and_then(|n| n.to_str()) != keep {
                std::fs::remove_file(&f).with_context(|| format!("cannot remove the old {}", f.display()))?;
            }
        }
        Ok(())
    }

    fn start(&mut self, resume_at: Option<(&str, u64)>) -> Result<Sink> {
        self.remove_others(resume_at.map(|(name, _)| name))?;
        let file = match resume_at {
            Some((name, len)) => EventFile::resume(&self.dir.join(name), len)?,
            None => {
                let mut f = EventFile::create(&self.dir)?;
                let indented: String = self.config_yaml.lines().map(|l| format!("    {l}\n")).collect();
                f.text(Some(0), "config", &indented)?;
                f.flush()?;
                f
            }
        };
        let sink = Arc::new(Mutex::new(file));
        self.file = Some(sink.clone());
        Ok(sink)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_check_value() {
        // The CRC-32C check value (RFC 3720 B.4 uses the same polynomial).
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
    }

    #[test]
    fn write_read_resume() {
        let dir = std::env::temp_dir().join(format!("hl-tb-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut f = EventFile::create(&dir).unwrap();
        f.scalars(10, &[("eval/x".into(), 0.5), ("eval/y".into(), -2.0)]).unwrap();
        f.text(None, "videos", "videos/eval_10.mp4").unwrap();
        f.sync().unwrap();
        let mark = f.bytes();
        f.scalars(20, &[("eval/x".into(), 0.75)]).unwrap();
        f.flush().unwrap();
        let path = f.path().to_path_buf();
        drop(f);
        let ev = read_dir(&dir).unwrap();
        assert_eq!(ev[0].file_version.as_deref(), Some("brain.Event:2"));
        assert_eq!(ev[1].step, 10);
        assert_eq!(ev[1].scalars, vec![("eval/x".to_string(), 0.5), ("eval/y".to_string(), -2.0)]);
        assert_eq!(ev[2].texts, vec![("videos".to_string(), "videos/eval_10.mp4".to_string())]);
        assert_eq!(ev[2].step, 10);
        assert_eq!(ev.len(), 4);
        // Resume at the mark: the row at step 20 is cut and written again once.
        let mut f = EventFile::resume(&path, mark).unwrap();
        f.scalars(20, &[("eval/x".into(), 0.25)]).unwrap();
        f.flush().unwrap();
        let ev = read_dir(&dir).unwrap();
        assert_eq!(ev.len(), 4);
        assert_eq!(ev[3].scalars, vec![("eval/x".to_string(), 0.25)]);
        // A torn record is an error naming the byte; a mark past the end is refused.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(bytes.len() - 3);
        assert!(parse(&bytes).unwrap_err().to_string().contains("cut"));
        assert!(EventFile::resume(&path, 1 << 20).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
