//! The learner benchmark as an ignored test (run with `--ignored --nocapture`);
//! uses mimalloc like the main binary.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[test]
#[ignore]
fn bench_learner_report() {
    let rounds = std::env::var("BENCH_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    println!("{}", hammerlab::bench_learner::bench_learner(rounds).unwrap());
}
