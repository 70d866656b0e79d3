//! CSV logs with a declared schema: the header is written once, every row has
//! the schema's columns in its order, and each row is flushed as it is
//! written, so a killed run leaves a file of complete, valid rows.

use anyhow::{bail, Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::tensorboard::Sink;

/// One CSV value. Numbers are written as numbers; `Missing` (an absent value)
/// is an empty field, which pandas and polars read as null.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Int(i64),
    Float(f64),
    Str(String),
    Missing,
}

impl From<i64> for Cell {
    fn from(v: i64) -> Self {
        Cell::Int(v)
    }
}
impl From<i32> for Cell {
    fn from(v: i32) -> Self {
        Cell::Int(v.into())
    }
}
impl From<u64> for Cell {
    fn from(v: u64) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<bool> for Cell {
    fn from(v: bool) -> Self {
        Cell::Int(v.into())
    }
}
impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::Float(v)
    }
}
impl From<f32> for Cell {
    fn from(v: f32) -> Self {
        Cell::Float(v.into())
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Str(v.to_string())
    }
}
impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::Str(v)
    }
}

impl Cell {
    fn write(&self, out: &mut impl Write) -> std::io::Result<()> {
        match self {
            Cell::Int(v) => write!(out, "{v}"),
            // Shortest text that round-trips; non-finite values have no CSV number.
            Cell::Float(v) if v.is_finite() => write!(out, "{v:?}"),
            Cell::Float(_) | Cell::Missing => Ok(()),
            Cell::Str(s) if s.contains([',', '"', '\n', '\r']) => write!(out, "\"{}\"", s.replace('"', "\"\"")),
            Cell::Str(s) => write!(out, "{s}"),
        }
    }
}

/// A CSV file with a fixed schema.
pub struct CsvLog {
    path: PathBuf,
    columns: Vec<&'static str>,
    out: BufWriter<File>,
    rows: u64,
    /// Bytes in the file (header included): everything written is flushed.
    bytes: u64,
    /// The run's TensorBoard event file, which gets every row's numbers too.
    tb: Option<Sink>,
}

impl CsvLog {
    /// Create (truncate) `path` and write the header. (A run's logs come from
    /// [`super::RunDir::csv`], which gives them the run's event file too.)
    pub fn create(path: impl AsRef<Path>, columns: &[&'static str]) -> Result<Self> {
        Self::create_with(path, columns, None)
    }

    /// [`CsvLog::create`] whose rows also go to the event file `tb`.
    pub fn create_with(path: impl AsRef<Path>, columns: &[&'static str], tb: Option<Sink>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut log = CsvLog { path, columns: columns.to_vec(), out: BufWriter::new(file), rows: 0, bytes: 0, tb };
        let header = columns.join(",");
        writeln!(log.out, "{header}").and_then(|_| log.out.flush()).with_context(|| log.io_context())?;
        log.bytes = header.len() as u64 + 1;
        Ok(log)
    }

    /// Reopen a log written by [`CsvLog::create`] to continue it after its
    /// first `bytes` bytes (a length [`CsvLog::bytes`] returned): what follows
    /// them (rows written after that point, a half-written last row) is cut
    /// off. The header must be this schema's.
    pub fn resume(path: impl AsRef<Path>, columns: &[&'static str], bytes: u64) -> Result<Self> {
        Self::resume_with(path, columns, bytes, None)
    }

    /// [`CsvLog::resume`] whose rows also go to the event file `tb`.
    pub fn resume_with(path: impl AsRef<Path>, columns: &[&'static str], bytes: u64, tb: Option<Sink>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let header = columns.join(",");
        let (file, kept) = crate::base::durable::reopen_at_mark(&path, bytes, |kept| {
            let text = String::from_utf8_lossy(kept);
            match text.lines().next() {
                Some(h) if h == header && text.ends_with('\n') => Ok(()),
                Some(h) if h != header && text.ends_with('\n') => bail!(
                    "its columns are '{h}' but this hammerlab writes '{header}': the run was started by another \
                     version and cannot be resumed by this one (delete resume.safetensors to start it over)"
                ),
                _ => bail!("its first {bytes} bytes are not a '{header}' log cut at a row end"),
            }
        })?;
        let rows = kept.iter().filter(|&&b| b == b'\n').count() as u64 - 1;
        Ok(CsvLog { path, columns: columns.to_vec(), out: BufWriter::new(file), rows, bytes, tb })
    }

    /// Make what was written durable (`fsync`; rows are already flushed).
    pub fn sync(&self) -> Result<()> {
        self.out.get_ref().sync_data().with_context(|| format!("cannot sync {}", self.path.display()))
    }

    /// Bytes in the file so far, header included.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// The schema.
    pub fn columns(&self) -> &[&'static str] {
        &self.columns
    }

    /// Rows written so far (header excluded).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// After a failed write: drop what the buffer still holds and truncate the
    /// file to the rows counted as written (best effort: the disk may be gone).
    fn cut_back(&mut self) {
        let file = self.out.get_ref().try_clone();
        // A fresh writer on the same file: the old one's unwritten bytes are discarded, not retried.
        if let Ok(f) = file {
            let _ = f.set_len(self.bytes);
            use std::io::Seek;
            let mut g = f;
            let _ = g.seek(std::io::SeekFrom::Start(self.bytes));
            let old = std::mem::replace(&mut self.out, BufWriter::new(g));
            let (_, _) = old.into_parts();
        }
    }

    fn io_context(&self) -> String {
        format!("cannot write {}", self.path.display())
    }

    /// Write one row: exactly one cell per column, in schema order. The row is
    /// formatted whole before it is written, then flushed.
    pub fn row(&mut self, cells: &[Cell]) -> Result<()> {
        if cells.len() != self.columns.len() {
            bail!(
                "{}: row has {} values for {} columns ({})",
                self.path.display(),
                cells.len(),
                self.columns.len(),
                self.columns.join(",")
            );
        }
        let mut line = Vec::with_capacity(16 * cells.len());
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                line.push(b',');
            }
            c.write(&mut line).expect("write to Vec");
        }
        line.push(b'\n');
        if let Err(e) = self.out.write_all(&line).and_then(|_| self.out.flush()) {
            // A full disk may have taken part of the row: cut the file back to
            // its last whole row, so that every row in it stays valid.
            self.cut_back();
            return Err(anyhow::Error::from(e).context(self.io_context()));
        }
        self.rows += 1;
        self.bytes += line.len() as u64;
        if let Some(tb) = &self.tb {
            let (step, scalars) = self.scalars(cells);
            let mut f = tb.lock().expect("event file");
            f.scalars(step, &scalars).and_then(|_| f.flush())?;
        }
        Ok(())
    }

    /// A row as TensorBoard scalars: the step (the `frame` cell, `step` for
    /// the logs of [`super::tensorboard::STEP_BY_STEP`], else the first
    /// integer cell, else the row's number) and `<csv name>/<labels>/<column>`
    /// = value for every other number; label columns
    /// ([`super::tensorboard::LABELS`]) name the series instead of being one.
    fn scalars(&self, cells: &[Cell]) -> (i64, Vec<(String, f32)>) {
        use super::tensorboard::LABELS;
        let stem = self.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let by = if super::tensorboard::STEP_BY_STEP.contains(&stem.as_str()) { "step" } else { "frame" };
        let step_col =
            self.columns.iter().position(|c| *c == by).or_else(|| cells.iter().position(|c| matches!(c, Cell::Int(_))));
        let step = match step_col.map(|i| &cells[i]) {
            Some(Cell::Int(v)) => *v,
            Some(Cell::Float(v)) if v.is_finite() => *v as i64,
            _ => self.rows as i64,
        };
        let mut prefix = stem;
        for (col, c) in self.columns.iter().zip(cells) {
            if LABELS.contains(col) {
                match c {
                    Cell::Int(v) => prefix.push_str(&format!("/{col}={v}")),
                    Cell::Str(s) => prefix.push_str(&format!("/{col}={s}")),
                    _ => {}
                }
            }
        }
        let mut out = Vec::with_capacity(cells.len());
        for (i, (col, c)) in self.columns.iter().zip(cells).enumerate() {
            let v = match c {
                Cell::Int(v) => *v as f64,
                Cell::Float(v) if v.is_finite() => *v,
                _ => continue,
            };
            if Some(i) != step_col && !LABELS.contains(col) {
                out.push((format!("{prefix}/{col}"), v as f32));
            }
        }
        (step, out)
    }

    /// Write a row given as `(column, value)` pairs; every schema column must
    /// be named exactly once (order free), so a misspelt metric is an error.
    pub fn record(&mut self, pairs: &[(&str, Cell)]) -> Result<()> {
        let mut cells = Vec::with_capacity(self.columns.len());
        for col in &self.columns {
            let mut found = pairs.iter().filter(|(k, _)| k == col);
            match (found.next(), found.next()) {
                (Some((_, v)), None) => cells.push(v.clone()),
                (None, _) => bail!("{}: no value for column '{col}'", self.path.display()),
                (Some(_), Some(_)) => bail!("{}: column '{col}' given twice", self.path.display()),
            }
        }
        if let Some((k, _)) = pairs.iter().find(|(k, _)| !self.columns.contains(k)) {
            bail!("{}: '{k}' is not a column ({})", self.path.display(), self.columns.join(","));
        }
        self.row(&cells)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_and_quoting() {
        let dir = std::env::temp_dir().join(format!("hl-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.csv");
        let mut log = CsvLog::create(&p, &["frame", "step", "x", "name"]).unwrap();
        log.row(&[0usize.into(), 0usize.into(), 0.1f64.into(), "a,b".into()]).unwrap();
        log.record(&[("step", 2i64.into()), ("frame", 4i64.into()), ("x", f64::NAN.into()), ("name", "c".into())])
            .unwrap();
        assert!(log.row(&[1i64.into()]).is_err());
        assert!(log.record(&[("frame", 1i64.into())]).is_err());
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "frame,step,x,name\n0,0,0.1,\"a,b\"\n4,2,,c\n");
        assert_eq!(log.bytes(), text.len() as u64);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn resume_cuts_back_to_the_mark() {
        let dir = std::env::temp_dir().join(format!("hl-csv-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.csv");
        let cols = &["frame", "step"];
        let mut log = CsvLog::create(&p, cols).unwrap();
        log.row(&[1i64.into(), 1i64.into()]).unwrap();
        let mark = log.bytes();
        log.row(&[2i64.into(), 2i64.into()]).unwrap();
        drop(log);
        // A torn row after the full one.
        std::fs::write(&p, [std::fs::read(&p).unwrap(), b"3,".to_vec()].concat()).unwrap();
        let mut log = CsvLog::resume(&p, cols, mark).unwrap();
        assert_eq!(log.rows(), 1);
        log.row(&[5i64.into(), 5i64.into()]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "frame,step\n1,1\n5,5\n");
        assert_eq!(log.bytes(), 19);
        drop(log);
        // A mark past the end, a mark inside a row and another schema are refused.
        assert!(CsvLog::resume(&p, cols, 100).is_err());
        assert!(CsvLog::resume(&p, cols, 13).is_err());
        let other = CsvLog::resume(&p, &["frame", "x"], 15).err().map(|e| format!("{e:#}")).unwrap_or_default();
        assert!(other.contains("columns are 'frame,step'") && other.contains("another version"), "{other}");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "frame,step\n1,1\n5,5\n");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// One CSV line's fields, as [`CsvLog`] writes them (a quoted field may hold
/// commas and doubled quotes).
pub fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}
