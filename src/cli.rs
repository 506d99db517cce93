//! What every `goat-*` binary shares: the exit-code contract, worker shares for cluster array
//! jobs, progress bars that only draw on a terminal, and error printing.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// Exit code: everything ran and nothing was wrong.
pub const EXIT_OK: u8 = 0;
/// Exit code: the run completed but found problems (bad items, warnings asked to fail).
pub const EXIT_PROBLEMS: u8 = 1;
/// Exit code: the run could not do its job (bad arguments, unreadable input, I/O failure).
pub const EXIT_ERROR: u8 = 2;

/// This process's deterministic share of a batch: item `i` belongs to worker `i % workers`.
///
/// N processes started with `--worker 0..N --workers N` (a Slurm job array from
/// `SLURM_ARRAY_TASK_ID`, a Kubernetes Indexed Job from `JOB_COMPLETION_INDEX`) cover every item
/// exactly once with no other coordination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct WorkerShare {
    /// This worker's index, `0..workers`.
    pub worker: u64,
    /// Number of workers.
    pub workers: u64,
}

impl Default for WorkerShare {
    fn default() -> Self {
        Self {
            worker: 0,
            workers: 1,
        }
    }
}

impl WorkerShare {
    /// A validated share.
    pub fn new(worker: u64, workers: u64) -> crate::Result<Self> {
        if workers == 0 || worker >= workers {
            return Err(crate::Error::config(
                "cli",
                format!("--worker must be below --workers, got worker {worker} of {workers}"),
            ));
        }
        Ok(Self { worker, workers })
    }

    /// Whether item `index` is this worker's.
    pub fn includes(&self, index: u64) -> bool {
        index % self.workers == self.worker
    }
}

/// The `--worker I --workers N` flags, flattened into every batch tool's arguments.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ShareArgs {
    /// This process's share of the work: items with index % workers == worker (Slurm:
    /// $SLURM_ARRAY_TASK_ID; Kubernetes Indexed Job: $JOB_COMPLETION_INDEX).
    #[arg(long, default_value_t = 0, value_name = "I")]
    pub worker: u64,
    /// Number of processes sharing the work.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub workers: u64,
}

impl ShareArgs {
    /// The validated share.
    pub fn share(&self) -> crate::Result<WorkerShare> {
        WorkerShare::new(self.worker, self.workers)
    }
}

/// A progress bar drawn on stderr only when stderr is a terminal and `quiet` is off.
pub fn progress(len: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}")
            .expect("valid template"),
    );
    bar
}

/// Turns a binary's result into its exit code, printing an error once (exit 2).
pub fn exit_code<E: std::fmt::Display>(
    tool: &str,
    result: Result<u8, E>,
) -> std::process::ExitCode {
    match result {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            print_error(tool, &e);
            std::process::ExitCode::from(EXIT_ERROR)
        }
    }
}

/// Prints an error once to stderr, prefixed with the tool name.
pub fn print_error(tool: &str, err: &dyn std::fmt::Display) {
    eprintln!("{tool}: error: {err}");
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
}
