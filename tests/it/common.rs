//! Helpers shared by the end-to-end tests (`use crate::common::...`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (the binary's working directory in every test).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `hammerlab` binary, run in the repository root with plain progress
/// output and without the test-only stall hook.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hammerlab"));
    c.current_dir(root()).env("HAMMERLAB_PLAIN", "1").env_remove("HAMMERLAB_STALL_AT_FRAME");
    c
}

/// A fresh (removed if present) temporary path, unique per calling test file, process and `name`.
#[track_caller]
pub fn tmp(name: &str) -> PathBuf {
    let caller = std::panic::Location::caller().file();
    let file = Path::new(caller).file_stem().and_then(|s| s.to_str()).unwrap_or("test");
    let p = std::env::temp_dir().join(format!("hl-{file}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}
