//! `goat-eval`: see [`goat_cli::tools::eval`] (and `docs/tools/goat-eval.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-eval")
}
