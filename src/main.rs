// The system allocator: with the fused ops (src/nets/fused.rs) glibc malloc
// measured as fast as mimalloc on one thread and faster with the two-thread
// learner (bench/README.md), so no global allocator is installed.

fn main() {
    // candle and the fused ops read these on every matmul: at these sizes one
    // thread per op is fastest (bench/README.md); the learner uses the second
    // core by splitting the ensemble (`agent.learner_threads`), not inside ops.
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            // SAFETY: single-threaded here, before anything reads the environment.
            unsafe { std::env::set_var(var, "1") };
        }
    }
    // HAMMERLAB_PHYSICS=fast: MuJoCo's own AVX build (`make fast-physics`); may execute this program again.
    if let Err(e) = hammerlab::sim::physics::select() {
        eprintln!("hammerlab: {e}");
        std::process::exit(2);
    }
    std::process::exit(hammerlab::cli::main());
}
