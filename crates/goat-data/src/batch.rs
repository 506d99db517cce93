//! What batch jobs share, below every job module: worker shares, progress reporting, and the
//! report trait the binaries finish a run with. A leaf module (it uses no other module of the
//! crate but the error type), so jobs and the CLI layer can both depend on it without a cycle.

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

/// How a long library job reports its progress, without the library naming a terminal type:
/// the binaries pass the bar of `cli::progress`, tests and benchmarks [`NoProgress`]. Steps may be
/// reported from several threads at once.
pub trait Progress: Sync {
    /// The job has `len` steps.
    fn start(&self, len: u64);
    /// `n` more steps are done.
    fn inc(&self, n: u64);
    /// The job is over.
    fn finish(&self);
}

/// Progress that goes nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&self, _len: u64) {}
    fn inc(&self, _n: u64) {}
    fn finish(&self) {}
}

/// `value` as pretty-printed JSON, the form of every `--json` report.
pub fn pretty_json(value: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(value).expect("reports serialise")
}

/// The report of a batch job (a run over frames, scenes or shards) as `cli::finish` prints it.
pub trait BatchReport: serde::Serialize {
    /// The bad items, one message each, for stderr.
    fn errors(&self) -> Vec<String>;

    /// Whether the run exits exit code 1 (`cli::EXIT_PROBLEMS`): it has errors.
    fn has_problems(&self) -> bool {
        !self.errors().is_empty()
    }
}
