//! Helpers shared by the end-to-end tests (`use crate::common::...`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (the binary's working directory in every test).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `hammerlab` binary, run in the repository root with plain progress
/// output and without the test-only stall hook. The run dies with the thread
/// that started it: a test process killed from outside (a timeout of
/// cargo-mutants, a Ctrl-C of `cargo test`) leaves no run behind, even one
/// stuck where it never polls its Ctrl-C flag.
pub fn bin() -> Command {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(env!("CARGO_BIN_EXE_hammerlab"));
    c.current_dir(root()).env("HAMMERLAB_PLAIN", "1").env_remove("HAMMERLAB_STALL_AT_FRAME");
    // SAFETY: the closure runs in the forked child before exec and calls only
    // async-signal-safe functions (prctl, getppid).
    unsafe {
        c.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have gone before the prctl took effect.
            if libc::getppid() == 1 {
                libc::_exit(137);
            }
            Ok(())
        });
    }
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
