//! `goat-augment`: see [`goat_cli::tools::augment`] (and `docs/tools/goat-augment.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-augment")
}
