//! The library's one error type, split by who is at fault.
//!
//! Codecs work on byte slices and do not know file names; the file-level functions in
//! [`crate::formats`] attach the path with [`Error::at`], so every message a user sees names the
//! file and the offending value ("left.pfm: pfm: scale must be non-zero, got 0").

use std::fmt;
use std::path::{Path, PathBuf};

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Who is at fault for an [`Error`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Reading or writing the file system failed.
    Io,
    /// The input bytes are not a valid file of the expected format.
    Decode,
    /// The value cannot be written in the requested format (e.g. a disparity of 300 into KITTI PNG).
    Encode,
    /// The input declares sizes beyond the configured [`crate::Limits`].
    Limit,
    /// The caller asked for something inconsistent (a bad option, a missing scale factor).
    Config,
    /// Inputs that must agree do not (a pair of views, a disparity and its image, of other
    /// sizes).
    Mismatch,
}

/// What is wrong, as data: the cases callers and reports tell apart, with their numbers
/// (`goat-validate` maps each to a stable kind). The message says the same in words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Problem {
    /// The payload is not the length the header implies: shorter (`actual < expected`, a
    /// truncated download) or longer (trailing bytes).
    PayloadLength {
        /// Bytes the header implies.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// A PNG of another bit depth or colour type than the format needs (an 8-bit PNG where
    /// KITTI's 16-bit one was expected).
    PngType {
        /// The file's bits per sample.
        bit_depth: u8,
        /// Its PNG colour type code (0 grey, 2 RGB, 3 palette, 4 grey+alpha, 6 RGBA).
        color_type: u8,
    },
    /// An output would be written over one of the run's own inputs (the same file by device
    /// and inode: a symlink, a hard link or another spelling of it).
    OutputIsInput,
    /// Two inputs (or two outputs of one input) map to one output file.
    OutputCollision,
    /// An output directory lies inside the dataset the run reads, where only a flag that asks
    /// for it may put one (goat-validate's `--html-inside-root`).
    OutputInsideInput,
    /// An output would replace an existing file that this output directory's claims or journal
    /// do not record as its own (a file the user put there).
    NotOurs,
    /// A flag asks for more than the memory limits allow: `requested` of something that may
    /// be at most `max`.
    FlagBeyondLimit {
        /// The value asked for.
        requested: u64,
        /// The largest value the limits allow.
        max: u64,
    },
    /// What was asked for needs a Cargo feature of goat-data that this build was compiled
    /// without (`onnx`, `parquet`, `hdf5`, `exr`).
    FeatureDisabled {
        /// The feature's name.
        feature: &'static str,
    },
    /// Two files that must have one size do not.
    SizeMismatch {
        /// The size the first one sets (width, height).
        expected: (u64, u64),
        /// The other one's.
        found: (u64, u64),
    },
    /// A disparity map too sparse for a rule that needs dense ground truth (LiDAR-like maps
    /// for the left-only occlusion rule, `crate::occlusion::LeftOnly`).
    SparseGroundTruth {
        /// Pixels with ground truth.
        valid: u64,
        /// Pixels of the map.
        pixels: u64,
        /// Pixels with ground truth the rule needs at least.
        required: u64,
    },
}

/// An error with the file it concerns (when known) and a message naming the offending value.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    path: Option<PathBuf>,
    /// Short format or subsystem tag, e.g. `"pfm"`, `"kitti-png"`.
    context: &'static str,
    message: String,
    problem: Option<Problem>,
    source: Option<std::io::Error>,
}

impl Error {
    /// A decode error for format `context`.
    pub fn decode(context: &'static str, message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Decode, context, message)
    }

    /// An encode error for format `context`.
    pub fn encode(context: &'static str, message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Encode, context, message)
    }

    /// A limit error for format `context`.
    pub fn limit(context: &'static str, message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Limit, context, message)
    }

    /// What needs the Cargo feature `feature`, in a build without it
    /// ([`Problem::FeatureDisabled`]).
    pub fn feature_disabled(context: &'static str, feature: &'static str) -> Self {
        Self::config(
            context,
            format!(
                "needs goat-data's `{feature}` Cargo feature, which this build was compiled \
                 without (build with `--features {feature}`)"
            ),
        )
        .with_problem(Problem::FeatureDisabled { feature })
    }

    /// A configuration error (a bad flag or option value, a missing tool) in `context`.
    pub fn config(context: &'static str, message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Config, context, message)
    }

    /// Inputs of other sizes: `found` where `expected` was required; the message names both.
    pub fn size_mismatch(
        context: &'static str,
        message: impl Into<String>,
        expected: (usize, usize),
        found: (usize, usize),
    ) -> Self {
        let to64 = |(w, h): (usize, usize)| (w as u64, h as u64);
        Self::new(ErrorKind::Mismatch, context, message).with_problem(Problem::SizeMismatch {
            expected: to64(expected),
            found: to64(found),
        })
    }

    /// Refuses two inputs of different sizes: `"{a} is WxH but {b} is WxH"`, a size mismatch
    /// with both sizes as data (`want`, `b`'s size, is the one expected).
    pub fn check_sizes(
        context: &'static str,
        (a, got): (&str, (usize, usize)),
        (b, want): (&str, (usize, usize)),
    ) -> Result<()> {
        if got == want {
            return Ok(());
        }
        let message = format!(
            "{a} is {}x{} but {b} is {}x{}",
            got.0, got.1, want.0, want.1
        );
        Err(Self::size_mismatch(context, message, want, got))
    }

    /// This error with `problem` as its data.
    #[must_use]
    pub fn with_problem(mut self, problem: Problem) -> Self {
        self.problem = Some(problem);
        self
    }

    /// What is wrong, as data, when the error is one of the [`Problem`]s.
    pub fn problem(&self) -> Option<Problem> {
        self.problem
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self {
            kind: ErrorKind::Io,
            path: Some(path.to_path_buf()),
            context: "io",
            message: source.to_string(),
            problem: None,
            source: Some(source),
        }
    }

    fn new(kind: ErrorKind, context: &'static str, message: impl Into<String>) -> Self {
        Self {
            kind,
            path: None,
            context,
            message: message.into(),
            problem: None,
            source: None,
        }
    }

    /// Attaches the file this error concerns, unless one is already attached.
    #[must_use]
    pub fn at(mut self, path: &Path) -> Self {
        if self.path.is_none() {
            self.path = Some(path.to_path_buf());
        }
        self
    }

    /// Who is at fault.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file this error concerns, when known.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The message without the path and format prefix.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.path {
            write!(f, "{}: ", p.display())?;
        }
        if self.kind == ErrorKind::Io {
            f.write_str(&self.message)
        } else {
            write!(f, "{}: {}", self.context, self.message)
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_ref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}
