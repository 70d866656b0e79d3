//! The learner benchmark with the system allocator (glibc malloc), to measure
//! what mimalloc buys (ignored; `--ignored --nocapture`).

#[test]
#[ignore]
fn bench_learner_report_system_allocator() {
    let rounds = std::env::var("BENCH_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    println!("{}", hammerlab::bench_learner::bench_learner(rounds).unwrap());
}
