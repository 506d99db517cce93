//! `goat-shards`: see [`goat_cli::tools::shards`] (and `docs/tools/goat-shards.md`).

fn main() -> std::process::ExitCode {
    goat_cli::main("goat-shards")
}
