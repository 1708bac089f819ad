fn main() {
    std::process::exit(rise_pso::cli::main());
}
