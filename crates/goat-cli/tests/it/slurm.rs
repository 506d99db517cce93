//! The README's Slurm job arrays on a real Slurm (Debian's `slurmctld`, `slurmd`, `munge`): a
//! one-node cluster on loopback, configured and started by `tools/slurm/cluster.sh` with all its
//! state in a temporary directory and stopped when the test ends. `sbatch --array=0-3 --wait`
//! runs goat-synth, goat-occgen lr, goat-occgen flip and goat-shards write as four-way worker
//! shares (`--worker "$SLURM_ARRAY_TASK_ID" --workers 4`), then `goat-shards merge`; every output
//! equals a one-process run byte for byte.
//!
//! Slurm is installed by `tools/test.sh` where it can be (root with apt-get: CI); elsewhere the
//! test says how to run it (`bash tools/slurm/cluster.sh install`, then `cargo test --test
//! slurm`) and passes, except under `CI=true`, where a missing Slurm is a failure.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{available, bin, files, repo, run_ok, synth_args, ALL_LAYOUTS};

const WORKERS: usize = 4;

fn on_path(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| {
        std::env::split_paths(&p).any(|d| d.join(name).is_file())
            || Path::new("/usr/sbin").join(name).is_file()
    })
}

/// A running one-node cluster, stopped on drop (also when the test fails).
struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let o = Command::new("bash")
            .arg(repo().join("tools/slurm/cluster.sh"))
            .arg("start")
            .arg(dir)
            .output()
            .unwrap();
        let c = Cluster {
            dir: dir.to_path_buf(),
        };
        assert!(
            o.status.success(),
            "cluster.sh start: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        c
    }

    /// Runs `cmd ... --worker "$SLURM_ARRAY_TASK_ID" --workers 4` as a job array and waits for it;
    /// fails the test if any task failed (sbatch --wait exits with the worst task's status).
    fn array(&self, name: &str, cmd: &[String]) {
        let quoted: Vec<String> = cmd.iter().map(|a| format!("'{a}'")).collect();
        let script = self.dir.join(format!("{name}.sh"));
        std::fs::write(
            &script,
            format!(
                "#!/bin/sh\nset -e\nexec {} --worker \"$SLURM_ARRAY_TASK_ID\" --workers {WORKERS}\n",
                quoted.join(" ")
            ),
        )
        .unwrap();
        let o = Command::new("sbatch")
            .env("SLURM_CONF", self.dir.join("slurm.conf"))
            .arg(format!("--array=0-{}", WORKERS - 1))
            .arg("--wait")
            .arg("--export=ALL")
            .arg(format!("--job-name={name}"))
            .arg("-o")
            .arg(self.dir.join(format!("{name}-%a.log")))
            .arg(&script)
            .output()
            .unwrap();
        let logs: String = (0..WORKERS)
            .map(|i| {
                std::fs::read_to_string(self.dir.join(format!("{name}-{i}.log")))
                    .unwrap_or_default()
            })
            .collect();
        assert!(
            o.status.success(),
            "{name} array: {}{}\n{logs}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }

    /// Runs `job(DIR)` (a program and its arguments) once as one process into `t/NAME-one`, and
    /// as a job array into `t/NAME-array`; returns both directories.
    fn one_and_array(
        &self,
        t: &Path,
        name: &str,
        job: impl Fn(&Path) -> Vec<String>,
    ) -> (PathBuf, PathBuf) {
        let (one, arr) = (
            t.join(format!("{name}-one")),
            t.join(format!("{name}-array")),
        );
        let cmd = job(&one);
        run_ok(Command::new(&cmd[0]).args(&cmd[1..]));
        self.array(name, &job(&arr));
        (one, arr)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(repo().join("tools/slurm/cluster.sh"))
            .arg("stop")
            .arg(&self.dir)
            .status();
    }
}

/// The binary `name` and then `args`, as a job's command line.
fn job(name: &str, args: &[String]) -> Vec<String> {
    let exe = bin(name).get_program().to_string_lossy().into_owned();
    std::iter::once(exe).chain(args.iter().cloned()).collect()
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// The files a run leaves that are outputs (not locks, journals, or per-share summaries and
/// lists, which name their share).
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    files(dir, |p| {
        let meta = p.components().any(|c| {
            let c = c.as_os_str().to_string_lossy();
            c.starts_with('.')
        });
        let top = p.components().count() == 1;
        let n = p.to_string_lossy();
        let per_share = top
            && (n.starts_with("goat-synth") || n.starts_with("goat-occgen"))
            && (n.ends_with(".json") || n.ends_with(".list"));
        !meta && !per_share
    })
}

#[test]
fn job_arrays_on_slurm_equal_one_process_runs() {
    if !available(
        on_path("sbatch") && on_path("slurmd") && on_path("munged"),
        "Slurm is not installed (tools/test.sh installs it with tools/slurm/cluster.sh install)",
        "no Slurm here; run `bash tools/slurm/cluster.sh install` (root, Debian) and `cargo test --test slurm`",
    ) {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cluster = Cluster::start(&t.join("cluster"));

    // goat-synth: 8 scenes in three layouts.
    let (one, arr) = cluster.one_and_array(t, "synth", |out| {
        job("goat-synth", &synth_args(out, 8, 96, 64, 24, ALL_LAYOUTS))
    });
    let want = outputs(&one);
    assert_eq!(want.len(), 8 * (6 + 4 + 7), "8 scenes, 17 files each");
    assert!(
        outputs(&arr) == want,
        "goat-synth: 4 Slurm tasks wrote the one-process bytes"
    );
    let root = one;

    // goat-occgen lr and flip over the dataset.
    for sub in ["lr", "flip"] {
        let (one, arr) = cluster.one_and_array(t, sub, |out| {
            let args = [sub, &s(&root), "--out", &s(out), "--quiet"].map(String::from);
            job("goat-occgen", &args)
        });
        let want = outputs(&one);
        assert!(want.len() >= 16, "{sub}: {} files", want.len());
        let got = outputs(&arr);
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>(),
            "{sub}"
        );
        assert!(
            got == want,
            "goat-occgen {sub}: 4 Slurm tasks wrote the one-process bytes"
        );
    }

    // goat-shards write as an array, then one merge: the one-process shards and index.
    let (one, arr) = cluster.one_and_array(t, "shards", |out| {
        let args = ["write", &s(&root), "--out", &s(out), "--max-samples", "4"].map(String::from);
        job("goat-shards", &args)
    });
    assert!(
        !arr.join("index.json").exists(),
        "workers leave the index to merge"
    );
    run_ok(bin("goat-shards").arg("merge").arg(&arr));
    let want = outputs(&one);
    assert!(want.keys().any(|p| p.ends_with("index.json")));
    assert!(want.len() >= 7, "{} shard files", want.len());
    assert!(
        outputs(&arr) == want,
        "goat-shards: array + merge wrote the one-process bytes"
    );
    drop(cluster);
}
