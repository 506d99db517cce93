//! `goat-inspect`: see [`goat_cli::tools::inspect`] (and `docs/tools/goat-inspect.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-inspect")
}
