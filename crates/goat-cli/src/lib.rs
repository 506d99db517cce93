//! # goat-cli
//!
//! The eight `goat-*` command-line tools of [goat-data](goat_data): each one is a function
//! taking its command line and returning its exit code ([`run`], [`tools`]), called by a thin
//! binary (`src/bin/`) and by the Python package's console scripts (`pip install ./python`),
//! so both behave alike, exit codes included.
//!
//! This crate holds every flag definition ([`args`] for the flags and value enums several tools
//! take, each tool's own in its module of [`tools`]) and what the tools share: the exit-code
//! contract, worker shares for cluster array jobs, progress reporting (a bar that only draws on
//! a terminal), error printing, writing to stdout (a reader that went away, as in `| head`, ends
//! the run quietly) and parse-time checks of numeric flags. The library ([`goat_data`]) prints
//! nothing and never exits; this crate turns its values into text and exit codes.

use std::ffi::{OsStr, OsString};
use std::io::{IsTerminal, Write};
use std::marker::PhantomData;
use std::str::FromStr;

use clap::builder::TypedValueParser;
use indicatif::{ProgressBar, ProgressStyle};

pub mod args;
pub mod tools;

/// The allocator of the tools and of the Python extension that links this crate (feature
/// `mimalloc`, on by default and in the wheel): it keeps freed pages for the next frame or
/// sample, where the system allocator mapped, zeroed and unmapped each one's megabyte-sized
/// buffers again (a sixth of a SceneFlow sample's time in page faults, `docs/python.md`).
/// Memory handed to numpy keeps its Rust owner, so it is freed by the allocator that made it.
/// One declaration for both: a second `#[global_allocator]` in the extension would collide with
/// this one in a workspace build, which unifies this crate's features.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

pub use args::*;
pub use goat_data::batch::{pretty_json, BatchReport, NoProgress, Progress, WorkerShare};

/// A tool's entry point: its command line (the program name first) to its exit code.
pub type ToolMain = fn(Vec<OsString>) -> u8;

/// The tools by name, each with the function that runs it; the binaries and the Python console
/// scripts call them through [`run`], which starts the run's state ([`tool_name`], [`found`]).
pub const TOOLS: [(&str, ToolMain); 8] = [
    ("goat-augment", tools::augment::main),
    ("goat-eval", tools::eval::main),
    ("goat-inspect", tools::inspect::main),
    ("goat-manifest", tools::manifest::main),
    ("goat-occgen", tools::occgen::main),
    ("goat-shards", tools::shards::main),
    ("goat-synth", tools::synth::main),
    ("goat-validate", tools::validate::main),
];

/// Runs the tool named `tool` (`"goat-synth"`, ...) on `args` (its command line, the program
/// name first, as `std::env::args_os` gives it) and returns its exit code ([`EXIT_OK`],
/// [`EXIT_PROBLEMS`], [`EXIT_ERROR`]); `None` for a name that is not one of [`TOOLS`].
///
/// A run writes its report to stdout and its errors to stderr, as the binary does. A reader of
/// stdout that goes away ends the process ([`stdout_or_exit`]), as it ends the binary.
pub fn run(tool: &str, args: Vec<OsString>) -> Option<u8> {
    let (name, main) = TOOLS.iter().find(|(name, _)| *name == tool)?;
    begin(name);
    Some(main(args))
}

/// What a binary's `main` is: [`run`] on the process's command line.
pub fn main(tool: &str) -> std::process::ExitCode {
    let code = run(tool, std::env::args_os().collect()).unwrap_or(EXIT_ERROR);
    std::process::ExitCode::from(code)
}

/// The name of the tool running in this process, for messages ([`begin`]).
static TOOL: std::sync::Mutex<&str> = std::sync::Mutex::new("goat-data");

/// The start of a run of `tool`: messages name it and nothing found by an earlier run in the
/// same process ([`found`]) counts.
fn begin(tool: &'static str) {
    *TOOL.lock().unwrap_or_else(|e| e.into_inner()) = tool;
    FOUND.store(EXIT_OK, std::sync::atomic::Ordering::SeqCst);
}

/// The name of the tool running in this process (`goat-synth`, ...), which messages start with.
pub fn tool_name() -> &'static str {
    *TOOL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Parses `args` as the flags `P` with the conventions every tool shares (its version, help
/// for every flag, text at most 100 columns wide), as a binary does: help and version are
/// printed (exit 0), a bad command line is printed with its usage (exit 2); `Err` carries
/// that exit code.
pub fn parse<P: clap::Parser>(args: Vec<OsString>) -> Result<P, u8> {
    let command = P::command()
        .name("goat-data")
        .version(env!("CARGO_PKG_VERSION"))
        .max_term_width(100)
        .help_expected(true);
    command
        .try_get_matches_from(args)
        .and_then(|matches| P::from_arg_matches(&matches))
        .map_err(|e| {
            // As clap's own `exit`: help to stdout, errors to stderr.
            let _ = e.print();
            u8::try_from(e.exit_code()).unwrap_or(EXIT_ERROR)
        })
}

/// A tool's `main`: parses `args` as `P` ([`parse`]), runs `run` on the flags and turns its
/// result into the exit code ([`exit_code`], errors printed once, prefixed with `tool`).
pub fn run_parsed<P: clap::Parser, E: std::fmt::Display>(
    tool: &str,
    args: Vec<OsString>,
    run: impl FnOnce(P) -> Result<u8, E>,
) -> u8 {
    match parse::<P>(args) {
        Ok(flags) => exit_code(tool, run(flags)),
        Err(code) => code,
    }
}

/// The entries of the manifest at `manifest`, or where there is none those a scan of `root`
/// finds ([`goat_data::dataset::scan_tree`]): what every tool that takes `--manifest` reads. Files
/// the scan left out because they resolve outside the root are named on stderr and make the
/// run's status 1 ([`found`]).
pub fn entries(
    manifest: Option<&std::path::Path>,
    root: &std::path::Path,
) -> goat_data::Result<Vec<goat_data::manifest::Entry>> {
    match manifest {
        Some(m) => goat_data::manifest::read(m),
        None => {
            let scanned = goat_data::dataset::scan_tree(root)?;
            report_outside(tool_name(), root, &scanned);
            Ok(scanned.entries)
        }
    }
}

/// Names on stderr the files below `root` that a scan leaves out because they resolve outside
/// it (symbolic links out of the tree), and makes the run's status 1 when there are any
/// ([`found`]): what every tool that scans a root calls, so no frame is dropped without a word.
pub fn warn_outside(tool: &str, root: &std::path::Path) -> goat_data::Result<()> {
    report_outside(tool, root, &goat_data::dataset::scan_tree(root)?);
    Ok(())
}

/// Names on stderr each file a scan of `root` left out (one that resolves outside it, a sample
/// naming a file that is not UTF-8, a FIFO or other special file) and makes the run's status 1 when there are any.
pub fn report_outside(tool: &str, root: &std::path::Path, scanned: &goat_data::dataset::Scanned) {
    for m in scanned.left_out_messages(root) {
        print_error(tool, &m);
    }
    if scanned.left_out_any() {
        found(EXIT_PROBLEMS);
    }
}

/// Exit code: everything ran and nothing was wrong.
pub const EXIT_OK: u8 = 0;
/// Exit code: the run completed but found problems (bad items, warnings asked to fail).
pub const EXIT_PROBLEMS: u8 = 1;
/// Exit code: the run could not do its job (bad arguments, unreadable input, I/O failure).
pub const EXIT_ERROR: u8 = 2;

/// The `--worker I --workers N` flags, flattened into every batch tool's arguments.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ShareArgs {
    /// This process's share of the work: items with index % workers == worker (Slurm:
    /// $SLURM_ARRAY_TASK_ID; Kubernetes Indexed Job: $JOB_COMPLETION_INDEX).
    #[arg(long, default_value_t = 0, value_name = "I", value_parser = non_negative::<u64>(), allow_negative_numbers = true)]
    pub worker: u64,
    /// Number of processes sharing the work.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = positive::<u64>(), allow_negative_numbers = true)]
    pub workers: u64,
}

impl ShareArgs {
    /// The validated share.
    pub fn share(&self) -> goat_data::Result<WorkerShare> {
        WorkerShare::new(self.worker, self.workers)
    }
}

/// A terminal bar ([`progress`]): its length is set at the start and it is cleared at the end.
pub struct Bar(ProgressBar);

impl Progress for Bar {
    fn start(&self, len: u64) {
        self.0.set_length(len);
    }
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

/// A progress bar drawn on stderr only when stderr is a terminal and `quiet` is off; the job
/// sets its length when it starts ([`Progress::start`]).
pub fn progress(quiet: bool) -> Bar {
    if quiet || !std::io::stderr().is_terminal() {
        return Bar(ProgressBar::hidden());
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}")
            .expect("valid template"),
    );
    Bar(bar)
}

/// Turns a binary's result into its exit code, printing an error once (exit 2); a run that
/// completed ends with the higher of its code and what it recorded ([`found`]).
pub fn exit_code<E: std::fmt::Display>(tool: &str, result: Result<u8, E>) -> u8 {
    match result {
        // What the run recorded on the way ([`found`]) counts too: a sample left out by the
        // scan makes a clean run's status 1.
        Ok(code) => code.max(FOUND.load(std::sync::atomic::Ordering::SeqCst)),
        Err(e) => {
            print_error(tool, &e);
            EXIT_ERROR
        }
    }
}

/// Prints an error once to stderr, prefixed with the tool name.
pub fn print_error(tool: &str, err: &dyn std::fmt::Display) {
    eprintln!("{tool}: error: {err}");
}

/// The exit code of a run that completed: [`EXIT_PROBLEMS`] when it found `problems`, else
/// [`EXIT_OK`].
pub fn status(problems: bool) -> u8 {
    if problems {
        EXIT_PROBLEMS
    } else {
        EXIT_OK
    }
}

/// The end of a batch run: prints the report's errors to stderr (prefixed with `tool`), then
/// the report on stdout (as JSON with `json`, else `text()`), and returns the exit code.
pub fn finish(
    tool: &str,
    report: &impl BatchReport,
    json: bool,
    text: impl FnOnce() -> String,
) -> u8 {
    let code = found(status(report.has_problems()));
    for e in report.errors() {
        print_error(tool, &e);
    }
    let text = if json {
        pretty_json(report) + "\n"
    } else {
        text()
    };
    stdout_or_exit(tool, |w| w.write_all(text.as_bytes()));
    code
}

/// The exit code a run ends with when its stdout reader goes away ([`stdout_or_exit`]): what
/// the run has found so far ([`found`]).
static FOUND: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(EXIT_OK);

/// Records the exit code of what the run has found so far (the highest one recorded wins), so
/// that a closed pipe (`goat-inspect BAD.pfm ... | head -c1`) still ends with it: call it before
/// printing a report whose status is known. Returns `code`.
pub fn found(code: u8) -> u8 {
    FOUND.fetch_max(code, std::sync::atomic::Ordering::SeqCst);
    code
}

/// Runs `write` on the locked stdout and flushes it; the one place where the binaries write to
/// stdout (through [`out!`](crate::out) and [`outln!`](crate::outln)).
///
/// A reader that has gone away (`goat-inspect ... | head`: `ErrorKind::BrokenPipe`) is a normal
/// end, as in ripgrep: the process exits at once, with nothing on stderr, with the status of what
/// the run had found ([`found`]: 0, or 1 when it had found problems). Any other write error
/// (a full disk, say) is printed once, prefixed with `tool`, and the process exits 2
/// ([`EXIT_ERROR`]). Call it only once the run's work is done: either exit skips destructors.
pub fn stdout_or_exit(tool: &str, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) {
    let mut out = std::io::stdout().lock();
    let result = write(&mut out).and_then(|()| out.flush());
    drop(out);
    if let Err(e) = result {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(i32::from(FOUND.load(std::sync::atomic::Ordering::SeqCst)));
        }
        print_error(tool, &format_args!("cannot write to stdout: {e}"));
        std::process::exit(i32::from(EXIT_ERROR));
    }
}

/// `print!` for the `goat-*` binaries: writes to stdout through [`cli::stdout_or_exit`]
/// (a closed pipe exits 0 quietly, another write error exits 2 with one message) instead of
/// panicking. Error messages name the running tool ([`tool_name`]).
///
/// [`cli::stdout_or_exit`]: crate::stdout_or_exit
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::stdout_or_exit(
            $crate::tool_name(),
            |w| ::std::io::Write::write_fmt(w, ::core::format_args!($($arg)*)),
        )
    };
}

/// `println!` for the `goat-*` binaries: [`out!`](crate::out) and a newline, in one write call.
#[macro_export]
macro_rules! outln {
    () => {
        $crate::out!("\n")
    };
    ($($arg:tt)*) => {
        $crate::stdout_or_exit(
            $crate::tool_name(),
            |w| {
                ::std::io::Write::write_fmt(w, ::core::format_args!($($arg)*))?;
                ::std::io::Write::write_all(w, b"\n")
            },
        )
    };
}

/// A number type that a numeric flag can hold (the types the `goat-*` binaries use).
pub trait FlagNumber: FromStr + Copy + Send + Sync + 'static {
    /// Whether the type is an integer (the rules then speak of whole numbers).
    const WHOLE: bool;
    /// The value as `f64`, for the range checks (exact enough for a sign and finiteness).
    fn to_f64(self) -> f64;
}

impl FlagNumber for f32 {
    const WHOLE: bool = false;
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl FlagNumber for f64 {
    const WHOLE: bool = false;
    fn to_f64(self) -> f64 {
        self
    }
}

impl FlagNumber for u64 {
    const WHOLE: bool = true;
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl FlagNumber for usize {
    const WHOLE: bool = true;
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// What a numeric flag accepts beyond parsing as its type. Floats must also be finite (no
/// `nan`, `inf`, or literals that overflow to infinity).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NumberRule {
    /// Zero or more.
    NonNegative,
    /// More than zero (for integers: at least 1).
    Positive,
}

/// A clap value parser for a numeric flag: parses `T` and applies a [`NumberRule`], so that a
/// bad value is a usage error (exit 2) naming the flag and the value, e.g. `invalid value 'nan'
/// for '--threshold <PX>': --threshold must be a finite number >= 0, got nan`.
#[derive(Debug)]
pub struct NumberParser<T> {
    rule: NumberRule,
    number: PhantomData<fn() -> T>,
}

impl<T> Clone for NumberParser<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for NumberParser<T> {}

impl<T: FlagNumber> NumberParser<T> {
    /// A parser with this rule.
    pub fn new(rule: NumberRule) -> Self {
        Self {
            rule,
            number: PhantomData,
        }
    }

    /// What the flag accepts, as in "--flag must be {expected}".
    pub fn expected(&self) -> &'static str {
        match (T::WHOLE, self.rule) {
            (true, NumberRule::NonNegative) => "a whole number >= 0",
            (true, NumberRule::Positive) => "a whole number >= 1",
            (false, NumberRule::NonNegative) => "a finite number >= 0",
            (false, NumberRule::Positive) => "a finite number > 0",
        }
    }

    /// Parses and checks one value; the error is "{flag} must be {expected}, got {text}".
    pub fn check(&self, flag: &str, text: &str) -> Result<T, String> {
        let ok = |v: T| {
            let x = v.to_f64();
            x.is_finite()
                && match self.rule {
                    NumberRule::NonNegative => x >= 0.0,
                    NumberRule::Positive => x > 0.0,
                }
        };
        match text.parse::<T>() {
            Ok(v) if ok(v) => Ok(v),
            _ => Err(format!("{flag} must be {}, got {text}", self.expected())),
        }
    }
}

impl<T: FlagNumber> TypedValueParser for NumberParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        let flag = arg.map_or_else(
            || "the value".to_string(),
            |a| match a.get_long() {
                Some(long) => format!("--{long}"),
                None => a.get_id().to_string(),
            },
        );
        let parser = *self;
        // A closure parser gets clap's own error layout ("invalid value 'V' for '--flag <N>'")
        // and exit code (2, a usage error).
        let check = move |text: &str| parser.check(&flag, text);
        check.parse_ref(cmd, arg, value)
    }
}

/// `--flag` value parser: a number > 0 (floats finite: scales, maximum disparities, focal
/// lengths; integers >= 1: counts where zero is meaningless).
pub fn positive<T: FlagNumber>() -> NumberParser<T> {
    NumberParser::new(NumberRule::Positive)
}

/// `--flag` value parser: a number >= 0 (floats finite: thresholds in pixels; integers: any,
/// such as seeds and indices), with the same message layout as [`positive`].
pub fn non_negative<T: FlagNumber>() -> NumberParser<T> {
    NumberParser::new(NumberRule::NonNegative)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_partition_the_items() {
        let shares: Vec<WorkerShare> = (0..3).map(|w| WorkerShare::new(w, 3).unwrap()).collect();
        for i in 0..100 {
            assert_eq!(shares.iter().filter(|s| s.includes(i)).count(), 1);
        }
        assert!(WorkerShare::new(3, 3).is_err());
        assert!(WorkerShare::new(0, 0).is_err());
    }

    #[test]
    fn number_parsers_check_their_rule() {
        let t = non_negative::<f32>();
        assert_eq!(t.check("--threshold", "0"), Ok(0.0));
        assert_eq!(t.check("--threshold", "1.5"), Ok(1.5));
        for bad in ["nan", "NaN", "inf", "-inf", "-1", "-0.5", "1e39", "", "one"] {
            assert_eq!(
                t.check("--threshold", bad),
                Err(format!(
                    "--threshold must be a finite number >= 0, got {bad}"
                ))
            );
        }
        assert_eq!(positive::<f32>().check("--scale", "4"), Ok(4.0));
        assert!(positive::<f32>().check("--scale", "0").is_err());
        assert!(positive::<f64>().check("--fx", "-0").is_err());
        assert_eq!(positive::<f64>().check("--fx", "1e300"), Ok(1e300));
        assert!(positive::<f64>().check("--fx", "1e309").is_err());
        assert_eq!(positive::<usize>().check("--copies", "3"), Ok(3));
        assert_eq!(
            positive::<usize>().check("--copies", "0"),
            Err("--copies must be a whole number >= 1, got 0".to_string())
        );
        assert!(positive::<u64>().check("--count", "1.0").is_err());
        assert_eq!(non_negative::<u64>().check("--seed", "0"), Ok(0));
        assert_eq!(
            non_negative::<usize>().check("--limit", "-1"),
            Err("--limit must be a whole number >= 0, got -1".to_string())
        );
    }
}
