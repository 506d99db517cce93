//! `goat-occgen lr`: dense occlusion ground truth for whole datasets from left-right checks.
//!
//! Per frame: read both disparity maps, run the [`LrCheck`], write each view's mask in the
//! requested [`OutputFormats`] under the output directory (mirroring the dataset's paths), then
//! record the frame in a journal. Frames run in parallel (rayon) and nothing per frame outlives
//! it, so peak memory does not grow with the number of frames.
//!
//! Resume: the journal `.goat-occgen/done-{params}-{worker}-of-{workers}.txt` lists finished
//! frames for one set of parameters (a hash of the check's knobs and the output formats). A rerun
//! with the same parameters skips them; changed parameters recompute everything. Every output is
//! written under a temporary name and renamed, and a frame is journaled only after all its files
//! are in place, so a killed run never leaves a frame half-done yet marked finished.

use std::collections::HashSet;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::cli::WorkerShare;
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::formats::pfm::StoredRows;
use crate::formats::{self, middlebury, ReadOptions};
use crate::io::{recycle, write_atomic};
use crate::labels::LabelMap;
use crate::occlusion::LrCheck;
use crate::pairs::{relative_path, DisparityPair};

/// Which files to write per view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct OutputFormats {
    /// `STEM.npy`: bool, true = occluded (GOAT's loaders read these).
    pub npy: bool,
    /// `STEM.png`: 1-bit PNG, white = occluded (STTR's format).
    pub png: bool,
    /// `STEM.nocc.png`: Middlebury levels, 255 visible, 128 occluded, 0 unknown.
    pub middlebury: bool,
}

impl Default for OutputFormats {
    fn default() -> Self {
        Self {
            npy: true,
            png: true,
            middlebury: false,
        }
    }
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct LrOptions {
    /// The check's knobs.
    pub check: LrCheck,
    /// The convention the knobs came from (recorded in the summary).
    pub convention: String,
    /// Files to write.
    pub outputs: OutputFormats,
    /// How to read disparity files.
    pub read: ReadOptions,
    /// This process's share of the frames.
    pub share: WorkerShare,
    /// Recompute frames the journal lists as done.
    pub overwrite: bool,
}

/// Running totals, shared by the worker threads.
#[derive(Debug, Default)]
struct Timers {
    decode_ns: AtomicU64,
    check_ns: AtomicU64,
    encode_ns: AtomicU64,
}

/// Occluded-fraction statistics over frames.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FractionStats {
    /// Mean over frames.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl FractionStats {
    pub(crate) fn of(v: &[f64]) -> Option<Self> {
        (!v.is_empty()).then(|| Self {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            min: v.iter().cloned().fold(f64::INFINITY, f64::min),
            max: v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// The JSON summary of a run.
#[derive(Debug, Clone, Serialize)]
pub struct LrReport {
    /// Frames found (all workers).
    pub frames: usize,
    /// Frames of this worker's share.
    pub assigned: usize,
    /// Frames computed in this run.
    pub written: usize,
    /// Frames skipped because the journal lists them as done with these parameters.
    pub skipped: usize,
    /// Frames that failed.
    pub failed: usize,
    /// The convention name and every knob.
    pub convention: String,
    /// The knobs actually used (after overrides).
    pub check: LrCheck,
    /// Output formats.
    pub outputs: OutputFormats,
    /// Hash of the parameters (names the journal).
    pub params_hash: String,
    /// Occluded fraction (occluded or out of view) of the left views written in this run.
    pub occluded_left: Option<FractionStats>,
    /// Occluded fraction of the right views written in this run.
    pub occluded_right: Option<FractionStats>,
    /// Seconds spent decoding, checking and encoding+writing, summed over threads.
    pub seconds: Timings,
    /// Errors, one per bad frame (the first 1000).
    pub errors: Vec<String>,
    /// The GOAT-style file list written, if any.
    pub goat_list: Option<PathBuf>,
    /// Frames left out of the GOAT list because their images were not found.
    pub list_missing_images: usize,
}

/// Time split of a run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Timings {
    /// Reading and decoding both disparity maps.
    pub decode: f64,
    /// The left-right check.
    pub check: f64,
    /// Encoding and writing the outputs.
    pub encode: f64,
}

/// A stable hash of the parameters that change the outputs.
pub fn params_hash(check: &LrCheck, outputs: &OutputFormats) -> String {
    let text =
        serde_json::to_string(&(env!("CARGO_PKG_VERSION"), check, outputs)).expect("serialisable");
    format!("{:016x}", crate::rng::derive_seed(0, &text))
}

/// Writes one view's files; returns its occluded fraction (occluded or out of view).
pub(crate) fn write_view(
    out: &Path,
    stem: &Path,
    labels: &LabelMap,
    formats_: &OutputFormats,
) -> Result<f64> {
    let base = out.join(stem);
    let with = |suffix: &str| PathBuf::from(format!("{}{suffix}", base.display()));
    let (npy_bytes, png, occluded) = formats::encode_occlusion(labels, formats_.png)?;
    if formats_.npy {
        write_atomic(&with(".npy"), &npy_bytes)?;
    }
    if let Some(png) = png {
        write_atomic(&with(".png"), &png)?;
    }
    if formats_.middlebury {
        write_atomic(&with(".nocc.png"), &middlebury::encode_mask(labels)?)?;
    }
    recycle(npy_bytes);
    Ok(occluded as f64 / labels.data().len() as f64)
}

pub(crate) fn elapsed_ns(t: Instant) -> u64 {
    t.elapsed().as_nanos() as u64
}

/// A frame's two disparities, opened or read. Single-channel PFM pairs in this machine's byte
/// order stream through the check in bands of rows as the files store them (bottom row first,
/// non-finite values as they are): no whole map lands in memory, and no flipping or
/// canonicalising pass runs over them. Anything else is read into canonical maps.
enum FramePair {
    Stored(StoredRows, StoredRows),
    Maps(DisparityMap, DisparityMap),
}

impl FramePair {
    fn open(lp: &Path, rp: &Path, read: &ReadOptions) -> Result<Self> {
        if let Some((l, r)) = Self::stored(lp, rp, read)? {
            return Ok(Self::Stored(l, r));
        }
        let (l, _) = formats::read_disparity(lp, read)?;
        let (r, _) = formats::read_disparity(rp, read)?;
        Ok(Self::Maps(l, r))
    }

    /// Both files opened as stored, when both are single-channel PFMs in this machine's byte
    /// order and nothing forces another format.
    fn stored(
        lp: &Path,
        rp: &Path,
        read: &ReadOptions,
    ) -> Result<Option<(StoredRows, StoredRows)>> {
        if !formats::reads_as_pfm(lp, read) || !formats::reads_as_pfm(rp, read) {
            return Ok(None);
        }
        let open = |p: &Path| {
            formats::pfm::StoredRows::open(p, &read.limits)
                .map_err(|e| e.at(p))
                .map(|s| s.filter(|s| s.native))
        };
        let Some(l) = open(lp)? else {
            return Ok(None);
        };
        let Some(r) = open(rp)? else {
            return Ok(None);
        };
        Ok(Some((l, r)))
    }

    fn sizes(&self) -> ((usize, usize), (usize, usize)) {
        match self {
            Self::Stored(l, r) => ((l.width, l.height), (r.width, r.height)),
            Self::Maps(l, r) => ((l.width(), l.height()), (r.width(), r.height())),
        }
    }

    /// Labels of both views. Streamed pairs are read on the way; the time that takes is added
    /// to `read_ns`.
    fn check(self, check: &LrCheck, read_ns: &mut u64) -> Result<(LabelMap, LabelMap)> {
        let (l, r) = match self {
            Self::Stored(mut l, mut r) if check.kernel_covers(l.width) => {
                let (w, h) = (l.width, l.height);
                return check.run_bands_bottom_up(w, h, |bl, br| {
                    let t = Instant::now();
                    l.read_into(bl)?;
                    r.read_into(br)?;
                    *read_ns += elapsed_ns(t);
                    Ok(())
                });
            }
            // Knobs the kernel does not cover (bilinear sampling) need canonical maps.
            Self::Stored(l, r) => (
                l.read_all()?.into_disparity()?,
                r.read_all()?.into_disparity()?,
            ),
            Self::Maps(l, r) => (l, r),
        };
        let labels = check.run(&l, &r)?;
        recycle(l.into_data());
        recycle(r.into_data());
        Ok(labels)
    }
}

/// One frame: read, check, write. Returns the occluded fractions of both views.
fn process(
    root: &Path,
    out: &Path,
    pair: &DisparityPair,
    opts: &LrOptions,
    timers: &Timers,
) -> Result<(f64, f64)> {
    let t = Instant::now();
    let read = ReadOptions {
        scale: opts.read.scale.or(pair.scale),
        ..opts.read
    };
    let lp = root.join(&pair.left);
    let rp = root.join(&pair.right);
    let frame = FramePair::open(&lp, &rp, &read)?;
    let open_ns = elapsed_ns(t);
    let ((lw, lh), (rw, rh)) = frame.sizes();
    if (lw, lh) != (rw, rh) {
        return Err(Error::config(
            "occgen",
            format!(
                "left disparity is {lw}x{lh} but the right one ({}) is {rw}x{rh}",
                rp.display()
            ),
        )
        .at(&lp));
    }
    let t = Instant::now();
    let mut read_ns = 0;
    let (ll, lr) = frame.check(&opts.check, &mut read_ns)?;
    // A streamed pair is read inside the check; the split counts that time as decoding.
    let check_ns = elapsed_ns(t).saturating_sub(read_ns);
    timers
        .decode_ns
        .fetch_add(open_ns + read_ns, Ordering::Relaxed);
    timers.check_ns.fetch_add(check_ns, Ordering::Relaxed);
    let t = Instant::now();
    let fl = write_view(out, &pair.out_left, &ll, &opts.outputs)?;
    let fr = write_view(out, &pair.out_right, &lr, &opts.outputs)?;
    recycle(ll.into_data());
    recycle(lr.into_data());
    timers.encode_ns.fetch_add(elapsed_ns(t), Ordering::Relaxed);
    Ok((fl, fr))
}

fn journal_dir(out: &Path) -> PathBuf {
    out.join(".goat-occgen")
}

/// The resume journal of one worker: which frames are done for one set of parameters.
///
/// Lines are appended after a frame's files are all in place; only complete lines count, so
/// a line cut by a kill is ignored and the frame recomputed.
pub(crate) struct Journal {
    done: HashSet<String>,
    file: Mutex<std::fs::File>,
}

impl Journal {
    /// Opens (creating) the journal for `hash` and `share` under `out`; `overwrite` forgets
    /// what earlier runs finished.
    pub(crate) fn open(
        out: &Path,
        hash: &str,
        share: WorkerShare,
        overwrite: bool,
    ) -> Result<Self> {
        let mut done = HashSet::new();
        if !overwrite {
            if let Ok(entries) = std::fs::read_dir(journal_dir(out)) {
                for e in entries.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.starts_with(&format!("done-{hash}-")) {
                        if let Ok(text) = std::fs::read_to_string(e.path()) {
                            let complete = text.rsplit_once('\n').map_or("", |(a, _)| a);
                            done.extend(complete.lines().map(str::to_string));
                        }
                    }
                }
            }
        }
        std::fs::create_dir_all(journal_dir(out)).map_err(|e| Error::io(out, e))?;
        let path = journal_dir(out).join(format!(
            "done-{hash}-{}-of-{}.txt",
            share.worker, share.workers
        ));
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        // A kill can leave a line without its newline; end it so the next key starts cleanly.
        let previous = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        if previous.last().is_some_and(|&b| b != b'\n') {
            file.write_all(b"\n").map_err(|e| Error::io(&path, e))?;
        }
        Ok(Self {
            done,
            file: Mutex::new(file),
        })
    }

    /// Whether `key` was finished by an earlier run.
    pub(crate) fn is_done(&self, key: &str) -> bool {
        self.done.contains(key)
    }

    /// Records `key` as finished. A failed write only costs a recomputation on the next run.
    pub(crate) fn record(&self, key: &str) {
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        let _ = writeln!(f, "{key}");
    }
}

/// Refuses an output directory that is the dataset root; returns both canonical paths.
pub(crate) fn check_out_dir(root: &Path, out: &Path) -> Result<(PathBuf, PathBuf)> {
    let root_abs = std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let out_abs = std::fs::canonicalize(out).map_err(|e| Error::io(out, e))?;
    if out_abs == root_abs {
        return Err(Error::config(
            "occgen",
            "--out must not be the dataset root (inputs are never written to)",
        )
        .at(out));
    }
    Ok((root_abs, out_abs))
}

/// The suffix of per-worker summary files (`""` for a single worker, `.I-of-N` otherwise).
pub(crate) fn share_suffix(share: WorkerShare) -> String {
    if share.workers == 1 {
        String::new()
    } else {
        format!(".{}-of-{}", share.worker, share.workers)
    }
}

/// Runs the check over `pairs` (found under `root`), writing under `out`. Bad frames are reported
/// in the summary and the others go on; the summary is written to `out/goat-occgen.json` (or
/// `goat-occgen.I-of-N.json`) and returned.
pub fn run_lr(
    root: &Path,
    out: &Path,
    pairs: &[DisparityPair],
    mut discovery_errors: Vec<Error>,
    opts: &LrOptions,
    progress: &indicatif::ProgressBar,
) -> Result<LrReport> {
    let (root_abs, out_abs) = check_out_dir(root, out)?;
    let hash = params_hash(&opts.check, &opts.outputs);
    let share = opts.share;
    let mine: Vec<(usize, &DisparityPair)> = pairs
        .iter()
        .enumerate()
        .filter(|(i, _)| share.includes(*i as u64))
        .collect();
    let journal = Journal::open(out, &hash, share, opts.overwrite)?;
    let timers = Timers::default();
    progress.set_length(mine.len() as u64);
    // Per frame: None = skipped, Some(Ok(fractions)), Some(Err(message)).
    let results: Vec<Option<std::result::Result<(f64, f64), String>>> = mine
        .par_iter()
        .map(|(_, pair)| {
            let r = if journal.is_done(&pair.key) {
                None
            } else {
                let r = process(root, out, pair, opts, &timers).map_err(|e| e.to_string());
                if r.is_ok() {
                    journal.record(&pair.key);
                }
                Some(r)
            };
            progress.inc(1);
            r
        })
        .collect();
    progress.finish_and_clear();
    let (mut fl, mut fr, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    let mut skipped = 0;
    for r in &results {
        match r {
            None => skipped += 1,
            Some(Ok((a, b))) => {
                fl.push(*a);
                fr.push(*b);
            }
            Some(Err(e)) => errors.push(e.clone()),
        }
    }
    let failed = errors.len() + discovery_errors.len();
    let mut all_errors: Vec<String> = discovery_errors.drain(..).map(|e| e.to_string()).collect();
    all_errors.extend(errors);
    all_errors.truncate(1000);

    // GOAT's list: `left.png right.png dispL.pfm dispR.pfm occL.npy occR.npy`, relative to the
    // dataset root, for every frame of this share that is done (now or before).
    let suffix = share_suffix(share);
    let mut list_missing_images = 0;
    let goat_list = if opts.outputs.npy {
        let mut text = String::new();
        for ((_, pair), r) in mine.iter().zip(&results) {
            if matches!(r, Some(Err(_))) {
                continue;
            }
            let (Some(li), Some(ri)) = (&pair.left_image, &pair.right_image) else {
                list_missing_images += 1;
                continue;
            };
            let occ = |stem: &Path| {
                relative_path(&out_abs.join(format!("{}.npy", stem.display())), &root_abs)
            };
            text += &format!(
                "{} {} {} {} {} {}\n",
                li.display(),
                ri.display(),
                pair.left.display(),
                pair.right.display(),
                occ(&pair.out_left).display(),
                occ(&pair.out_right).display()
            );
        }
        let p = out.join(format!("goat-occgen{suffix}.list"));
        write_atomic(&p, text.as_bytes())?;
        Some(p)
    } else {
        None
    };
    let secs = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 / 1e9;
    let report = LrReport {
        frames: pairs.len(),
        assigned: mine.len(),
        written: fl.len(),
        skipped,
        failed,
        convention: opts.convention.clone(),
        check: opts.check,
        outputs: opts.outputs,
        params_hash: hash,
        occluded_left: FractionStats::of(&fl),
        occluded_right: FractionStats::of(&fr),
        seconds: Timings {
            decode: secs(&timers.decode_ns),
            check: secs(&timers.check_ns),
            encode: secs(&timers.encode_ns),
        },
        errors: all_errors,
        goat_list,
        list_missing_images,
    };
    let json = serde_json::to_vec_pretty(&report).expect("serialisable");
    write_atomic(&out.join(format!("goat-occgen{suffix}.json")), &json)?;
    Ok(report)
}
