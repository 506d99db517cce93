//! File I/O with the project's guarantees: errors name the path, and every output is written to
//! a temporary name in the same directory and renamed, so a killed run never leaves a
//! half-written file under a final name (and a rerun can trust any file it finds).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Reads a whole file.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    fs::read(path).map_err(|e| Error::io(path, e))
}

/// Reads a whole file as UTF-8 text.
pub fn read_text(path: &Path) -> Result<String> {
    fs::read_to_string(path).map_err(|e| Error::io(path, e))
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
pub fn with_file_bytes<T>(path: &Path, f: impl FnOnce(&[u8]) -> Result<T>) -> Result<T> {
    use std::io::Read;
    READ_BUFFER.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            buf.clear();
            let mut file = fs::File::open(path).map_err(|e| Error::io(path, e))?;
            file.read_to_end(&mut buf).map_err(|e| Error::io(path, e))?;
            f(&buf)
        }
        Err(_) => f(&read_file(path)?),
    })
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Writes `bytes` to `path` atomically: parent directories are created, the data goes to a
/// temporary file beside it, and the temporary file is renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let tmp = temp_name(path);
    let res = (|| {
        let mut f = fs::File::create(&tmp)?;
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
