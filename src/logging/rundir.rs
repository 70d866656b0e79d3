//! Run directories: `results/<config>/<YYYYmmdd-HHMMSS>_<overrides>/` holding
//! the resolved `config.yaml`, the CSV logs and a plain-text `log.txt`.

use anyhow::{Context, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::tensorboard::Board;
use super::CsvLog;

/// A run's folder and its text log.
pub struct RunDir {
    pub path: PathBuf,
    /// `resume=true`: continue from the folder's resume snapshot when it has one.
    pub resume: bool,
    /// Wall time of the run before this process resumed it (0 for a fresh run).
    pub resumed_after_s: f64,
    log: File,
    /// The run's TensorBoard event file (none with `logging.tensorboard=false`).
    board: Option<Board>,
}

/// Hydra's `override_dirname`: overrides sorted, joined by commas, with
/// characters that do not belong in a folder name replaced.
pub fn override_dirname(overrides: &[String]) -> String {
    let mut parts: Vec<String> = overrides
        .iter()
        .filter(|o| !o.starts_with("run_dir="))
        .map(|o| o.chars().map(|c| if c == '/' || c == ' ' || c.is_control() { '_' } else { c }).collect())
        .collect();
    parts.sort();
    let joined = parts.join(",");
    // Keep folder names within common filesystem limits.
    if joined.len() > 180 {
        let mut cut = 180;
        while !joined.is_char_boundary(cut) {
            cut -= 1;
        }
        joined[..cut].to_string()
    } else {
        joined
    }
}

impl RunDir {
    /// The default location for a run of `config` with `overrides` under `root`.
    pub fn default_path(root: &Path, config: &str, overrides: &[String]) -> PathBuf {
        let name = override_dirname(overrides);
        let stamp = super::timestamp();
        let base = if name.is_empty() { stamp } else { format!("{stamp}_{name}") };
        let mut path = root.join(config).join(&base);
        let mut k = 1;
        while path.exists() {
            path = root.join(config).join(format!("{base}_{k}"));
            k += 1;
        }
        path
    }

    /// Create the folder (and parents) and write `config.yaml`.
    pub fn create(path: PathBuf, config_yaml: &str) -> Result<Self> {
        std::fs::create_dir_all(&path).with_context(|| format!("cannot create run directory {}", path.display()))?;
        let cfg = path.join("config.yaml");
        std::fs::write(&cfg, config_yaml).with_context(|| format!("cannot write {}", cfg.display()))?;
        let log_path = path.join("log.txt");
        let log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        Ok(RunDir { path, resume: false, resumed_after_s: 0.0, log, board: None })
    }

    /// A file inside the run directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Append a line to `log.txt` (not printed).
    pub fn log(&mut self, line: &str) -> Result<()> {
        writeln!(self.log, "{line}").and_then(|_| self.log.flush()).context("cannot write log.txt")
    }

    /// Print a line above the progress bar and append it to `log.txt` (a
    /// run's notes while it trains: one per evaluation, starting `eval `, which
    /// a sweep shows above its job lines).
    pub fn note(&mut self, line: &str) -> Result<()> {
        super::progress::print_above(line);
        self.log(line)
    }

    /// A video this run wrote, named in its TensorBoard event file (a text
    /// summary `videos`: the path inside the run, at the last row's step).
    pub fn note_video(&mut self, path: &Path) -> Result<()> {
        match &mut self.board {
            Some(b) => b.note_file("videos", path),
            None => Ok(()),
        }
    }

    /// Give the run a TensorBoard event file, which every CSV log it opens
    /// writes to as well; `config_yaml` goes in first, as text.
    pub fn enable_tensorboard(&mut self, config_yaml: &str) {
        self.board = Some(Board::new(&self.path, config_yaml));
    }

    /// The run is over: its event file (if any) is flushed, fsynced and closed.
    pub fn close_tensorboard(&mut self) -> Result<()> {
        self.board.take().map_or(Ok(()), Board::close)
    }

    /// Create the CSV log `name` in the run, its rows going to the event file too.
    pub fn csv(&mut self, name: &str, columns: &[&'static str]) -> Result<CsvLog> {
        let tb = self.board.as_mut().map(Board::sink).transpose()?;
        CsvLog::create_with(self.file(name), columns, tb)
    }

    /// Reopen the CSV log `name` cut back to `bytes` (a resume), the event
    /// file first at the snapshot's `marks` (its name and length among them).
    pub fn csv_resumed(
        &mut self,
        name: &str,
        columns: &[&'static str],
        bytes: u64,
        marks: &BTreeMap<String, u64>,
    ) -> Result<CsvLog> {
        let tb = match &mut self.board {
            Some(b) => {
                b.resume(marks)?;
                Some(b.sink()?)
            }
            None => None,
        };
        CsvLog::resume_with(self.file(name), columns, bytes, tb)
    }

    /// The event file's name and length after an fsync, for a snapshot's marks.
    pub fn board_mark(&self) -> Result<Option<(String, u64)>> {
        self.board.as_ref().map_or(Ok(None), Board::mark)
    }

    /// Print a line and append it to `log.txt`.
    pub fn say(&mut self, line: &str) -> Result<()> {
        println!("{line}");
        self.log(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dirname_sorted_and_clean() {
        let o = vec!["utd=5".to_string(), "agent.num_critics=10".into(), "run_dir=x".into(), "xml=a/b".into()];
        assert_eq!(override_dirname(&o), "agent.num_critics=10,utd=5,xml=a_b");
    }
}
