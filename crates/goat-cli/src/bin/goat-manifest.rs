//! `goat-manifest`: see [`goat_cli::tools::manifest`] (and `docs/tools/goat-manifest.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-manifest")
}
