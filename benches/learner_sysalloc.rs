//! `cargo bench --bench learner_sysalloc`: the learner benchmark with the
//! system allocator (glibc malloc), as the `hammerlab` binary runs.

mod common;

fn main() {
    common::report();
}
