//! `goat-synth`: see [`goat_cli::tools::synth`] (and `docs/tools/goat-synth.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-synth")
}
