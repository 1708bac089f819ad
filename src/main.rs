fn main() {
    std::process::exit(rise_pso::app::main());
}
