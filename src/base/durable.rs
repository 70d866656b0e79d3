//! Files that are replaced whole: written beside their target, synced, then
//! renamed over it, the rename synced too. A crash, a power cut or a full disk
//! leaves the old file or the new one, never a mix (checkpoints, resume
//! snapshots, `sweep.yaml`). And files that only grow (the CSV logs, the
//! TensorBoard event file), continued from a snapshot's mark.

use anyhow::{bail, Context, Result};
use std::fs::File;
use std::path::Path;

/// Make `tmp` (written completely) the new `path`: fsync it, rename it over
/// `path`, fsync the folder.
pub fn replace_with(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::File::open(tmp)?.sync_all()?;
    std::fs::rename(tmp, path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::File::open(dir)?.sync_all()?;
    }
    Ok(())
}

/// Reopen a log file to continue it after its first `bytes` bytes (a resume
/// mark): `check` judges those bytes before anything is cut; then what follows
/// them is cut off and the file is positioned at the mark. Returns the file
/// and the bytes kept.
pub fn reopen_at_mark(path: &Path, bytes: u64, check: impl FnOnce(&[u8]) -> Result<()>) -> Result<(File, Vec<u8>)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("cannot reopen {} to resume", path.display()))?;
    let len = file.metadata().with_context(|| format!("cannot read {}", path.display()))?.len();
    if len < bytes {
        bail!("{} has {len} bytes, fewer than the {bytes} of the resume point: it was changed", path.display());
    }
    let mut kept = vec![0u8; bytes as usize];
    file.read_exact(&mut kept).with_context(|| format!("cannot read {}", path.display()))?;
    check(&kept).with_context(|| path.display().to_string())?;
    file.set_len(bytes).with_context(|| format!("cannot truncate {}", path.display()))?;
    file.seek(SeekFrom::Start(bytes))?;
    Ok((file, kept))
}

#[cfg(test)]
mod tests {
    #[test]
    fn replaces_whole() {
        let dir = std::env::temp_dir().join(format!("hl-durable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (tmp, path) = (dir.join("f.tmp"), dir.join("f"));
        std::fs::write(&path, "old").unwrap();
        std::fs::write(&tmp, "new").unwrap();
        super::replace_with(&tmp, &path).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert!(!tmp.exists());
        assert!(super::replace_with(&tmp, &path).is_err(), "a missing temporary file is an error");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
