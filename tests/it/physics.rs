//! The MuJoCo library a process runs on: Debian's by default, MuJoCo's own
//! AVX build with `HAMMERLAB_PHYSICS=fast` (fetched by `make test` as by
//! `make fast-physics`), named by `--version` and in every run's log.txt.

use crate::common::{bin, root, tmp};
use std::process::Command;

fn with_physics(physics: &str) -> Command {
    let mut c = bin();
    // `make test PHYSICS=fast` puts the fast folder on the loader path of the whole
    // suite: each case here chooses for itself.
    c.env_remove("LD_LIBRARY_PATH").env("HAMMERLAB_PHYSICS", physics);
    c
}

fn version(physics: &str) -> String {
    let out = with_physics(physics).arg("--version").output().unwrap();
    assert!(out.status.success(), "{physics}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The hammer env stepped by `hammerlab trace` with the same ten actions.
fn trace(physics: &str) -> Vec<Vec<f64>> {
    let actions = tmp(&format!("actions-{physics}"));
    std::fs::write(&actions, "0.5 0.2 -0.3 1\n".repeat(10)).unwrap();
    let out = with_physics(physics)
        .args(["trace", "--config", "off_policy", "--actions", actions.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{physics}: {}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_file(&actions);
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .skip(1)
        .map(|l| l.split(',').filter(|c| !c.is_empty()).map(|c| c.parse().unwrap()).collect())
        .collect()
}

#[test]
fn the_library_is_chosen_by_hammerlab_physics_and_named() {
    let fast_lib = root().join("assets/physics/libmujoco.so.2.2.2");
    assert!(fast_lib.is_file(), "make test fetches the fast library (assets/fetch.sh physics)");
    let debian = version("debian");
    assert!(debian.contains("MuJoCo 2.2.2: Debian's libmujoco (") && !debian.contains("assets/physics"), "{debian}");
    let fast = version("fast");
    assert!(fast.contains("the PyPI wheel's AVX build") && fast.contains("assets/physics/libmujoco.so.2.2.2"), "{fast}");
    // A bad choice: one line, exit 2, before anything runs.
    let out = with_physics("turbo").arg("--version").output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!((out.status.code(), err.trim().lines().count()), (Some(2), 1), "{err}");
    assert!(err.contains("HAMMERLAB_PHYSICS=turbo: choose 'debian'"), "{err}");

    // A run's log names its library.
    let dir = tmp("fast-run");
    let out = with_physics("fast")
        .args(["--config", "gridworld", "num_episodes=20", &format!("run_dir={}", dir.display())])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let log = std::fs::read_to_string(dir.join("log.txt")).unwrap();
    assert!(log.contains("MuJoCo 2.2.2: the PyPI wheel's AVX build"), "{log}");
    let _ = std::fs::remove_dir_all(&dir);

    // Both libraries step the same scene to the same states within float noise
    // (the builds differ in vector code, not in the model).
    let (a, b) = (trace("debian"), trace("fast"));
    assert_eq!((a.len(), a[0].len()), (b.len(), b[0].len()));
    let worst = a.iter().flatten().zip(b.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "largest difference over ten steps: {worst}");
}
