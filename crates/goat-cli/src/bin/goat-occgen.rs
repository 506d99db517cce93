//! `goat-occgen`: see [`goat_cli::tools::occgen`] (and `docs/tools/goat-occgen.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-occgen")
}
