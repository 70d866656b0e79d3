//! Files that are replaced whole: written beside their target, synced, then
//! renamed over it, the rename synced too. A crash, a power cut or a full disk
//! leaves the old file or the new one, never a mix (checkpoints, resume
//! snapshots, `sweep.yaml`).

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
