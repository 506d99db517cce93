//! `goat-validate`: see [`goat_cli::tools::validate`] (and `docs/tools/goat-validate.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-validate")
}
