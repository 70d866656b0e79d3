fn main() {
    std::process::exit(hammerlab::cli::main());
}
