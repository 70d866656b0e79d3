// mimalloc: candle's large temporaries page-fault under glibc malloc (SPEC §11).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    std::process::exit(hammerlab::cli::main());
}
