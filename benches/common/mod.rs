//! The learner benchmark's report, for the bench targets that differ only in
//! their global allocator.

pub fn report() {
    let rounds = std::env::var("BENCH_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    match hammerlab::bench::learner::bench_learner(rounds) {
        Ok(report) => println!("{report}"),
        Err(e) => {
            eprintln!("bench learner: {e:#}");
            std::process::exit(1);
        }
    }
}
