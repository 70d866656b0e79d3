//! Which MuJoCo 2.2.2 library this process runs on. The default is Debian's
//! `libmujoco.so.2.2.2` (the one the build links); `HAMMERLAB_PHYSICS=fast`
//! picks DeepMind's own build of the same version, which the `mujoco==2.2.2`
//! wheel on PyPI ships with AVX code (`make fast-physics` puts it in
//! `assets/physics/`). Both have the soname `libmujoco.so.2.2.2`, so the
//! choice is the dynamic loader's: [`select`] sets `LD_LIBRARY_PATH` and
//! executes the program again when the loaded library is not the chosen one.

use std::path::{Path, PathBuf};

/// The folder `make fast-physics` fills, relative to the checkout.
pub const FAST_DIR: &str = "assets/physics";
/// The environment variable that chooses the library: `debian` (default) or `fast`.
pub const VAR: &str = "HAMMERLAB_PHYSICS";
const REEXEC_MARK: &str = "HAMMERLAB_PHYSICS_REEXEC";

/// The file this process's MuJoCo library was loaded from (`/proc/self/maps`).
pub fn library_path() -> Option<PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    let path = maps.lines().filter_map(|l| l.split_whitespace().nth(5)).find(|p| p.contains("libmujoco"))?;
    Some(PathBuf::from(path))
}

/// The fast library's folder: beside the checkout this binary was built in.
pub fn fast_dir() -> PathBuf {
    super::resolve_path(Path::new(FAST_DIR))
}

fn is_fast(lib: &Path) -> bool {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    canon(lib).parent() == Some(canon(&fast_dir()).as_path())
}

/// One line naming the library: "MuJoCo 2.2.2: Debian's libmujoco (/usr/lib/…)"
/// or "MuJoCo 2.2.2: the PyPI wheel's AVX build (…/assets/physics/…)". Written
/// into every run's `log.txt` and printed by `hammerlab --version`.
pub fn describe() -> String {
    match library_path() {
        Some(p) if is_fast(&p) => format!("MuJoCo 2.2.2: the PyPI wheel's AVX build ({}, HAMMERLAB_PHYSICS=fast)", p.display()),
        Some(p) => format!("MuJoCo 2.2.2: Debian's libmujoco ({})", p.display()),
        None => "MuJoCo 2.2.2: library not found in this process's maps".to_string(),
    }
}

/// Honour `HAMMERLAB_PHYSICS` before anything else runs: for `fast`, when the
/// loaded library is not the fast one, execute this program again with the
/// fast folder first on `LD_LIBRARY_PATH` (the loader reads it only at
/// start). Returns an error line for a bad value or a missing library; on a
/// successful re-execution it does not return.
pub fn select() -> Result<(), String> {
    let choice = std::env::var(VAR).unwrap_or_default();
    match choice.as_str() {
        "" | "debian" => return Ok(()),
        "fast" => {}
        other => return Err(format!("{VAR}={other}: choose 'debian' (the default) or 'fast'")),
    }
    let dir = fast_dir();
    if !dir.join("libmujoco.so.2.2.2").is_file() {
        return Err(format!("{VAR}=fast: {}/libmujoco.so.2.2.2 is missing: run 'make fast-physics'", dir.display()));
    }
    if library_path().is_some_and(|p| is_fast(&p)) {
        return Ok(());
    }
    if std::env::var_os(REEXEC_MARK).is_some() {
        return Err(format!("{VAR}=fast: the loader still took {} after setting LD_LIBRARY_PATH", describe()));
    }
    use std::os::unix::process::CommandExt;
    let mut path = dir.into_os_string();
    if let Some(old) = std::env::var_os("LD_LIBRARY_PATH").filter(|o| !o.is_empty()) {
        path.push(":");
        path.push(old);
    }
    let exe = std::env::current_exe().map_err(|e| format!("{VAR}=fast: cannot locate this program: {e}"))?;
    let mut args = std::env::args_os();
    let arg0 = args.next().unwrap_or_else(|| exe.clone().into_os_string());
    let err = std::process::Command::new(&exe)
        .arg0(arg0)
        .args(args)
        .env("LD_LIBRARY_PATH", path)
        .env(REEXEC_MARK, "1")
        .exec();
    Err(format!("{VAR}=fast: cannot execute {} again: {err}", exe.display()))
}
