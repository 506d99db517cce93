//! File I/O with the project's guarantees: errors name the path, and every output is written to
//! a temporary name in the same directory and renamed, so a killed run never leaves a
//! half-written file under a final name (and a rerun can trust any file it finds).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Reads a whole regular file (see [`InputFile::open`] for what is refused): exactly the length
/// its metadata gives, so a file that grows while being read cannot grow the buffer.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    let mut input = InputFile::open(path)?;
    let mut buf = Vec::new();
    input.read_rest(&mut buf)?;
    Ok(buf)
}

/// [`read_file`] for files read into memory whole by a decoder: a file longer than
/// `limits.max_alloc` is refused from its metadata, before any byte is read, with both byte
/// counts in the message.
pub fn read_file_limited(path: &Path, limits: &crate::Limits) -> Result<Vec<u8>> {
    let mut input = InputFile::open(path)?;
    limits
        .check_file_len("io", input.len())
        .map_err(|e| e.at(path))?;
    let mut buf = Vec::new();
    input.read_rest(&mut buf)?;
    Ok(buf)
}

/// Most bytes [`read_text`] reads from a pipe.
const MAX_PIPED_TEXT: u64 = 64 << 20;

/// Reads a whole regular file as UTF-8 text (see [`read_file`]), or a named pipe's text (a
/// shell's `<(...)` for a list or a manifest), at most 64 MiB of it. Anything else that is not
/// a regular file (a directory, a device) is refused before it is opened.
pub fn read_text(path: &Path) -> Result<String> {
    #[cfg(unix)]
    let piped = {
        use std::os::unix::fs::FileTypeExt;
        fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo())
    };
    #[cfg(not(unix))]
    let piped = false;
    let bytes = if piped {
        use std::io::Read;
        let mut buf = Vec::new();
        let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
        file.take(MAX_PIPED_TEXT + 1)
            .read_to_end(&mut buf)
            .map_err(|e| Error::io(path, e))?;
        if buf.len() as u64 > MAX_PIPED_TEXT {
            return Err(Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("a pipe of more than {MAX_PIPED_TEXT} bytes of text"),
                ),
            ));
        }
        buf
    } else {
        read_file(path)?
    };
    String::from_utf8(bytes).map_err(|e| {
        Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("not UTF-8 text: {}", e.utf8_error()),
            ),
        )
    })
}

/// What a path that is not a regular file holds, for the message that refuses it.
fn file_type_name(t: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// A regular file opened for reading, with its length from metadata: the one way the library's
/// readers open an input, so that every one of them refuses what cannot be a data file (a
/// directory, a device such as `/dev/zero`, a FIFO, a socket) before reading, and knows the
/// file's size before deciding how much to read.
#[derive(Debug)]
pub struct InputFile {
    file: fs::File,
    len: u64,
    path: PathBuf,
}

impl InputFile {
    /// Opens `path` after checking from its metadata (symbolic links followed) that it is a
    /// regular file; anything else is an [`crate::ErrorKind::Io`] error saying what the path is,
    /// given before opening (opening a FIFO would block until a writer comes).
    pub fn open(path: &Path) -> Result<Self> {
        let not_regular = |t: fs::FileType| {
            Error::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "is {}, not a regular file; only regular files are read",
                        file_type_name(t)
                    ),
                ),
            )
        };
        let meta = fs::metadata(path).map_err(|e| Error::io(path, e))?;
        if !meta.is_file() {
            return Err(not_regular(meta.file_type()));
        }
        let file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
        // The path may have been replaced between the two calls: check what was opened.
        let meta = file.metadata().map_err(|e| Error::io(path, e))?;
        if !meta.is_file() {
            return Err(not_regular(meta.file_type()));
        }
        Ok(Self {
            file,
            len: meta.len(),
            path: path.to_path_buf(),
        })
    }

    /// The file's length in bytes, from its metadata when opened.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the file was empty when opened.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The path it was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Extends `buf`, which holds the file's first `buf.len()` bytes, to its first `n` bytes (or
    /// the whole file when it is shorter): headers are read with this before any payload.
    pub fn fill_to(&mut self, buf: &mut Vec<u8>, n: usize) -> Result<()> {
        use std::io::{Read, Seek, SeekFrom};
        let want = (n as u64).min(self.len);
        if (buf.len() as u64) >= want {
            return Ok(());
        }
        let path = &self.path;
        self.file
            .seek(SeekFrom::Start(buf.len() as u64))
            .map_err(|e| Error::io(path, e))?;
        let missing = want - buf.len() as u64;
        buf.try_reserve_exact(missing as usize)
            .map_err(|_| Error::limit("io", format!("cannot allocate {missing} bytes")).at(path))?;
        (&mut self.file)
            .take(missing)
            .read_to_end(buf)
            .map_err(|e| Error::io(path, e))?;
        Ok(())
    }

    /// Extends `buf`, which holds the file's first `buf.len()` bytes, to the whole file: exactly
    /// [`Self::len`] bytes are reserved and read (fewer if the file shrank meanwhile).
    pub fn read_rest(&mut self, buf: &mut Vec<u8>) -> Result<()> {
        let len = usize::try_from(self.len).map_err(|_| {
            Error::limit(
                "io",
                format!(
                    "file has {} bytes, more than this platform can hold",
                    self.len
                ),
            )
            .at(&self.path)
        })?;
        self.fill_to(buf, len)
    }

    /// Reads exactly `buf.len()` bytes starting at byte `offset` of the file.
    pub fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<()> {
        use std::io::{Read, Seek, SeekFrom};
        let path = &self.path;
        self.file
            .seek(SeekFrom::Start(offset))
            .map_err(|e| Error::io(path, e))?;
        self.file.read_exact(buf).map_err(|e| Error::io(path, e))
    }

    /// The open file, positioned wherever the last read left it.
    pub fn file_mut(&mut self) -> &mut fs::File {
        &mut self.file
    }

    /// The open file, for a reader that takes it over.
    pub fn into_file(self) -> fs::File {
        self.file
    }
}

thread_local! {
    /// One read buffer per thread, reused across files.
    static READ_BUFFER: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Element types of the per-thread buffer pools of [`reused_buffer`] and [`recycle`]: sample
/// storage of maps, label maps and encoded bytes, each with a pool of its own.
pub(crate) trait Pooled: Copy + 'static {
    /// Runs `f` on this thread's pool of `Self` buffers.
    fn with_pool<R>(f: impl FnOnce(&mut Vec<Vec<Self>>) -> R) -> R;
}

macro_rules! pooled {
    ($($t:ty => $pool:ident),* $(,)?) => {
        thread_local! {
            $(static $pool: std::cell::RefCell<Vec<Vec<$t>>> =
                const { std::cell::RefCell::new(Vec::new()) };)*
        }
        $(impl Pooled for $t {
            fn with_pool<R>(f: impl FnOnce(&mut Vec<Vec<Self>>) -> R) -> R {
                $pool.with(|p| f(&mut p.borrow_mut()))
            }
        })*
    };
}

pooled! {
    f32 => SAMPLE_POOL,
    u8 => BYTE_POOL,
    crate::labels::Label => LABEL_POOL,
}

/// Most buffers [`recycle`] keeps per thread and type (a frame holds two maps, two label maps,
/// and two views' encodings).
const POOL_SIZE: usize = 4;

/// A buffer of `len` values for a caller that overwrites all of them: recycled from this
/// thread's pool when one of that length is there (its stale values stay until overwritten),
/// else newly allocated and filled with `fill`. Batch jobs ask for buffers of the same sizes
/// frame after frame; reuse saves the zero-fill and the page faults of fresh multi-megabyte
/// allocations (about 6% of `goat-occgen lr` for the maps, measured). `None` if the
/// allocation fails.
pub(crate) fn reused_buffer<T: Pooled>(len: usize, fill: T) -> Option<Vec<T>> {
    let reused = T::with_pool(|pool| {
        let i = pool.iter().position(|v| v.len() == len)?;
        Some(pool.swap_remove(i))
    });
    reused.or_else(|| {
        let mut v = Vec::new();
        v.try_reserve_exact(len).ok()?;
        v.resize(len, fill);
        Some(v)
    })
}

/// Gives a buffer back for [`reused_buffer`] to hand out again on this thread.
pub(crate) fn recycle<T: Pooled>(v: Vec<T>) {
    T::with_pool(|pool| {
        if pool.len() < POOL_SIZE {
            pool.push(v);
        }
    });
}

/// Reads a whole file into a per-thread buffer that is reused from call to call, and passes its
/// bytes to `f`.
///
/// Batch jobs read thousands of same-size files; a fresh multi-megabyte buffer per file makes
/// the allocator map and unmap memory each time, and the page faults cost more than decoding
/// (1.39 ms against 0.46 ms for a 960x540 PFM, measured). Falls back to a fresh buffer if `f`
/// itself reads a file (re-entrancy).
///
/// The file is opened with [`InputFile::open`] (regular files only) and read to the length its
/// metadata gives.
pub fn with_file_bytes<T>(path: &Path, f: impl FnOnce(&[u8]) -> Result<T>) -> Result<T> {
    with_read_buffer(|buf| {
        InputFile::open(path)?.read_rest(buf)?;
        f(buf)
    })
}

/// Runs `f` on this thread's reusable read buffer, emptied first (a fresh buffer when `f` is
/// already running on this thread: re-entrancy). Readers that look at a file's header before
/// deciding how much of it to read fill it with [`InputFile::fill_to`] and
/// [`InputFile::read_rest`].
pub(crate) fn with_read_buffer<T>(f: impl FnOnce(&mut Vec<u8>) -> Result<T>) -> Result<T> {
    READ_BUFFER.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            buf.clear();
            let out = f(&mut buf);
            // A buffer that held one huge file is not kept for the thread's lifetime.
            if buf.capacity() > KEEP_READ_BUFFER {
                *buf = Vec::new();
            }
            out
        }
        Err(_) => f(&mut Vec::new()),
    })
}

/// Largest read buffer [`with_read_buffer`] keeps between calls (a 960x540 PFM is 2 MB; a
/// full-size Middlebury 2014 one 24 MB).
const KEEP_READ_BUFFER: usize = 64 << 20;

static COUNTER: AtomicU64 = AtomicU64::new(0);

fn temp_name(path: &Path, tag: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tag = if tag.is_empty() {
        String::new()
    } else {
        format!(".{tag}")
    };
    path.with_file_name(format!(".{name}{tag}.{}.{n}.tmp", std::process::id()))
}

/// Opens the lock file `path` for writing, creating it if needed and never truncating it: a lock
/// is taken on the handle, and the file's content is never read or written.
pub(crate) fn open_lock_file(path: &Path) -> Result<fs::File> {
    fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Takes `file`'s exclusive lock if it is free: `false` while another process holds it; an
/// error names `path`.
pub(crate) fn try_lock(file: &fs::File, path: &Path) -> Result<bool> {
    match file.try_lock() {
        Ok(()) => Ok(true),
        Err(fs::TryLockError::WouldBlock) => Ok(false),
        Err(fs::TryLockError::Error(e)) => Err(Error::io(path, e)),
    }
}

/// Writes `bytes` to `path` atomically: parent directories are created, the data goes to a
/// temporary file beside it, and the temporary file is renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_tagged(path, bytes, "")
}

/// [`write_atomic`] with a temporary name that carries `tag` (`.NAME.TAG.PID.N.tmp`), so the
/// batch worker that owns the tag can recognise its dead predecessors' leftovers
/// ([`crate::paths::OutDir`]).
pub fn write_atomic_tagged(path: &Path, bytes: &[u8], tag: &str) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let tmp = temp_name(path, tag);
    let res = (|| {
        // A new file, never one already there: a symbolic link planted under the temporary name
        // is refused instead of written through.
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.flush()?;
        drop(f);
        fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// A temporary path beside `path` carrying `tag`, for writers that stream into a file
/// themselves (shards); rename it over `path` when complete.
pub fn temp_path(path: &Path, tag: &str) -> PathBuf {
    temp_name(path, tag)
}

/// Lower-case hex of `bytes` (digests in summaries and indexes).
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// A stable identifier of `text`'s content: the first 8 bytes of its SHA-256, as 16 hex digits.
/// Names the parameter sets of journals and shard runs (a seed derivation is not a content
/// hash: it is built to spread seeds, not to tell contents apart).
pub fn content_hash(text: &str) -> String {
    use sha2::Digest;
    hex(&sha2::Sha256::digest(text.as_bytes())[..8])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b/out.bin");
        write_atomic(&p, b"hello").unwrap();
        write_atomic(&p, b"again").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"again");
        let names: Vec<_> = fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(names.len(), 1);
        let e = read_file(&dir.path().join("missing.pfm")).unwrap_err();
        assert!(e.to_string().contains("missing.pfm"), "{e}");
    }
}
