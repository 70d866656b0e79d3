//! `cargo bench --bench learner`: the learner benchmark (`hammerlab bench
//! learner`) with mimalloc as the global allocator, to compare against the
//! binary's system allocator (`--bench learner_sysalloc`). BENCH_ROUNDS sets
//! the rounds (default 5).

mod common;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    common::report();
}
