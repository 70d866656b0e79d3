//! Links Debian's MuJoCo 2.2.2 and OSMesa and compiles the C shim
//! (`src/sim/shim.c`) against the installed headers. A missing piece fails the
//! build with one line naming it and the fix, instead of a linker dump.
//!
//! Overrides: `MUJOCO_INCLUDE` (directory holding `mujoco/mujoco.h`),
//! `MUJOCO_LIB` (directory holding `libmujoco.so`).

use std::path::{Path, PathBuf};

const LIB_DIRS: &[&str] = &["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib"];

fn fail(msg: &str) -> ! {
    println!("cargo:warning={msg}");
    eprintln!("{msg}");
    std::process::exit(1);
}

fn find_lib(name: &str, override_dir: Option<&Path>) -> Option<PathBuf> {
    let file = format!("lib{name}.so");
    let dirs: Vec<PathBuf> = match override_dir {
        Some(d) => vec![d.to_path_buf()],
        None => LIB_DIRS.iter().map(PathBuf::from).collect(),
    };
    dirs.into_iter().find(|d| d.join(&file).exists())
}

fn main() {
    let inc = std::env::var_os("MUJOCO_INCLUDE").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("/usr/include"));
    let header = inc.join("mujoco/mujoco.h");
    let text = std::fs::read_to_string(&header).unwrap_or_else(|_| {
        fail(&format!(
            "hammerlab: MuJoCo 2.2.2 not found ({}): run 'make deps' (apt-get install libmujoco-dev)",
            header.display()
        ))
    });
    if !text.contains("#define mjVERSION_HEADER 222") {
        fail(&format!(
            "hammerlab: {} is not MuJoCo 2.2.2 (mjVERSION_HEADER != 222): install Debian 12's libmujoco-dev",
            header.display()
        ));
    }
    let osmesa_h = Path::new("/usr/include/GL/osmesa.h");
    if !osmesa_h.exists() {
        fail(
            "hammerlab: OSMesa not found (/usr/include/GL/osmesa.h): run 'make deps' (apt-get install libosmesa6-dev)",
        );
    }
    let mj_override = std::env::var_os("MUJOCO_LIB").map(PathBuf::from);
    let mj_dir = find_lib("mujoco", mj_override.as_deref()).unwrap_or_else(|| {
        fail("hammerlab: libmujoco.so not found (MuJoCo 2.2.2): run 'make deps' (apt-get install libmujoco-dev)")
    });
    let osmesa_dir = find_lib("OSMesa", None)
        .unwrap_or_else(|| fail("hammerlab: libOSMesa.so not found: run 'make deps' (apt-get install libosmesa6-dev)"));

    // After the checks, so that a failure prints only the one-line reason.
    println!("cargo:rerun-if-changed=src/sim/shim.c");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE");
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB");

    cc::Build::new().file("src/sim/shim.c").include(&inc).opt_level(2).warnings(true).compile("hammerlab_shim");

    println!("cargo:rustc-link-search=native={}", mj_dir.display());
    if osmesa_dir != mj_dir {
        println!("cargo:rustc-link-search=native={}", osmesa_dir.display());
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");
    println!("cargo:rustc-link-lib=dylib=OSMesa");
}
