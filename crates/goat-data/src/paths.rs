//! Where a run may read and where it may write: the dataset root its lists name files in, and
//! the output directory it owns, shared safely by several worker processes.
//!
//! The rules (`docs/safety.md`):
//! - An input named by a list or a manifest must resolve, after symlinks, inside the dataset
//!   root, unless the user asked otherwise ([`InputRoot::allow_outside`]).
//! - Every output path is relative to `--out` and must stay inside it: absolute paths and `..`
//!   are refused lexically ([`OutDir::join`]), and before a file is written its directory is
//!   resolved, so a symlink inside `--out` cannot lead outside ([`OutDir::write`]).
//! - A batch worker holds a lock for its share of one output directory ([`OutDir::open`]); its
//!   temporary files carry its worker index, so a starting worker removes only the temporary files
//!   of its own dead predecessors, never those of other workers still writing.

use std::fs::File;
use std::path::{Component, Path, PathBuf};

use crate::batch::WorkerShare;
use crate::error::{Error, Result};

/// A dataset root with its rule for inputs named by lists and manifests.
#[derive(Debug, Clone)]
pub struct InputRoot {
    given: PathBuf,
    abs: PathBuf,
    allow_outside: bool,
}

impl InputRoot {
    /// The root `root` (which must exist); `allow_outside` lets inputs resolve anywhere.
    pub fn new(root: &Path, allow_outside: bool) -> Result<Self> {
        let abs = std::fs::canonicalize(root).map_err(|e| Error::io(root, e))?;
        Ok(Self {
            given: root.to_path_buf(),
            abs,
            allow_outside,
        })
    }

    /// The root as the user gave it.
    pub fn path(&self) -> &Path {
        &self.given
    }

    /// The root with symlinks resolved.
    pub fn canonical(&self) -> &Path {
        &self.abs
    }

    /// Whether inputs may resolve outside the root.
    pub fn allow_outside(&self) -> bool {
        self.allow_outside
    }

    /// The file `rel` names (relative to the root, or absolute) with symlinks resolved, after
    /// checking it lies inside the root (unless allowed). Errors name the path as given.
    pub fn resolve(&self, rel: &Path) -> Result<PathBuf> {
        let joined = self.given.join(rel);
        let abs = std::fs::canonicalize(&joined).map_err(|e| Error::io(&joined, e))?;
        if !self.allow_outside && !abs.starts_with(&self.abs) {
            return Err(Error::config(
                "paths",
                format!(
                    "resolves to {}, outside the dataset root {} (inputs named by a list or \
                     manifest must lie inside it; pass --allow-outside-root to read it anyway)",
                    abs.display(),
                    self.abs.display()
                ),
            )
            .at(&joined));
        }
        Ok(abs)
    }

    /// A path relative to the root for `p` (as a list names it): an absolute path inside the
    /// root (as given or resolved) loses the root's prefix; anything else is returned as it is.
    pub fn relative(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            for base in [&self.abs, &self.given] {
                if let Ok(r) = p.strip_prefix(base) {
                    return r.to_path_buf();
                }
            }
        }
        p.to_path_buf()
    }
}

/// A relative output stem for an input path, safe to join under an output directory: `.` is
/// dropped; a path that is absolute or climbs with `..` (allowed only with
/// `--allow-outside-root`) is placed under `_outside/`, its root dropped and each `..` spelled
/// `_up`, so it can never leave the output directory.
pub fn output_stem(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    let mut outside = false;
    for c in p.components() {
        match c {
            Component::Normal(n) => out.push(n),
            Component::CurDir => {}
            Component::ParentDir => {
                outside = true;
                out.push("_up");
            }
            Component::RootDir | Component::Prefix(_) => outside = true,
        }
    }
    if outside {
        Path::new("_outside").join(out)
    } else {
        out
    }
}

/// Whether `p` is a plain relative path: only normal components (no root, no `..`, no `.`).
pub fn is_plain_relative(p: &Path) -> bool {
    p.components().all(|c| matches!(c, Component::Normal(_))) && p.components().next().is_some()
}

/// An output directory owned by one worker of a batch tool for the length of a run.
///
/// Opening takes a lock file `.goat-locks/{tool}-{I}-of-{N}.lock` (an OS file lock, released
/// when the process dies however it dies), so a second process for the same worker share is
/// refused while the first runs, and a starting worker knows that any temporary file tagged
/// with its share was left by a dead process and may be removed.
#[derive(Debug)]
pub struct OutDir {
    abs: PathBuf,
    tag: String,
    /// Held while the value lives (`None` only while opening).
    _lock: Option<File>,
}

/// The directory under an output directory that holds the worker locks.
pub const LOCK_DIR: &str = ".goat-locks";

impl OutDir {
    /// Creates `out` if needed and takes the lock of `share` for `tool` (refused while another
    /// live process holds it). Temporary files left by dead runs of the same share are removed.
    pub fn open(out: &Path, tool: &str, share: WorkerShare) -> Result<Self> {
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        let abs = std::fs::canonicalize(out).map_err(|e| Error::io(out, e))?;
        let name = format!("{tool}-{}-of-{}", share.worker, share.workers);
        let probe = Self {
            abs: abs.clone(),
            tag: String::new(),
            _lock: None,
        };
        let lock_path = probe.own_file(&Path::new(LOCK_DIR).join(format!("{name}.lock")))?;
        let lock = crate::io::open_lock_file(&lock_path)?;
        if !crate::io::try_lock(&lock, &lock_path)? {
            return Err(Error::config(
                "paths",
                format!(
                    "worker {} of {} of {tool} is already running on this output directory \
                     (lock {} is held); each share runs once at a time",
                    share.worker,
                    share.workers,
                    lock_path.display()
                ),
            )
            .at(out));
        }
        let dir = Self {
            abs,
            tag: name,
            _lock: Some(lock),
        };
        dir.remove_stale_temporaries();
        Ok(dir)
    }

    /// The directory, symlinks resolved.
    pub fn path(&self) -> &Path {
        &self.abs
    }

    /// The tag this worker's temporary files carry.
    pub fn temp_tag(&self) -> &str {
        &self.tag
    }

    /// `rel` under the directory; refuses anything but a plain relative path.
    pub fn join(&self, rel: &Path) -> Result<PathBuf> {
        if !is_plain_relative(rel) {
            return Err(Error::config(
                "paths",
                format!(
                    "output path {} is not a plain relative path (no root, no `..`): it would \
                     leave the output directory {}",
                    rel.display(),
                    self.abs.display()
                ),
            ));
        }
        Ok(self.abs.join(rel))
    }

    /// Writes `bytes` to `rel` atomically (temporary name tagged with this worker, then
    /// rename), after checking that its directory, symlinks resolved, lies inside.
    pub fn write(&self, rel: &Path, bytes: &[u8]) -> Result<()> {
        let path = self.join(rel)?;
        self.check_parent(&path)?;
        crate::io::write_atomic_tagged(&path, bytes, &self.tag)
    }

    /// Creates the parent directory of `path` (under this directory) one level at a time,
    /// checking each level before going into it: an existing level must be a directory that
    /// resolves inside (a symbolic link to elsewhere is refused before anything is created
    /// through it).
    pub fn check_parent(&self, path: &Path) -> Result<()> {
        let parent = path.parent().unwrap_or(&self.abs);
        let rel = parent.strip_prefix(&self.abs).map_err(|_| {
            Error::config(
                "paths",
                format!("{} is not under the output directory", path.display()),
            )
        })?;
        let mut cur = self.abs.clone();
        for c in rel.components() {
            cur.push(c);
            self.enter(&cur).map_err(|e| e.at(path))?;
        }
        Ok(())
    }

    /// Checks (creating it if missing) one directory level `dir` below this directory.
    fn enter(&self, dir: &Path) -> Result<()> {
        let outside = |real: &Path| {
            Error::config(
                "paths",
                format!(
                    "directory {} resolves to {}, outside the output directory {} (a symlink?)",
                    dir.display(),
                    real.display(),
                    self.abs.display()
                ),
            )
        };
        match std::fs::symlink_metadata(dir) {
            Ok(m) if m.is_dir() => Ok(()),
            Ok(m) if m.file_type().is_symlink() => {
                let real = std::fs::canonicalize(dir).map_err(|e| Error::io(dir, e))?;
                if !real.starts_with(&self.abs) || !real.is_dir() {
                    return Err(outside(&real));
                }
                Ok(())
            }
            Ok(_) => Err(Error::config(
                "paths",
                format!("{} exists and is not a directory", dir.display()),
            )),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => match std::fs::create_dir(dir) {
                Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => Err(Error::io(dir, e)),
                _ => Ok(()),
            },
            Err(e) => Err(Error::io(dir, e)),
        }
    }

    /// A file of the run's own bookkeeping (journal, lock) at `rel`: its directory is checked
    /// as for outputs, and the file itself must not be a symbolic link (it is opened for
    /// appending, not replaced).
    pub fn own_file(&self, rel: &Path) -> Result<PathBuf> {
        let path = self.join(rel)?;
        self.check_parent(&path)?;
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(Error::config(
                "paths",
                "is a symbolic link; the run's own files are never written through one",
            )
            .at(&path));
        }
        // A hard link is another name of some file, maybe an input: appending would write it.
        use std::os::unix::fs::MetadataExt;
        if let Ok(m) = std::fs::symlink_metadata(&path).map(|m| m.nlink()) {
            if m > 1 {
                return Err(Error::config(
                    "paths",
                    format!(
                        "has {m} hard links; the run's own files are never written through another file's name"
                    ),
                )
                .at(&path));
            }
        }
        Ok(path)
    }

    /// Removes this share's temporary files (`*.{tag}.*.tmp`) anywhere below the directory:
    /// the lock proves their writer is dead. Returns how many were removed.
    pub fn remove_stale_temporaries(&self) -> usize {
        let needle = format!(".{}.", self.tag);
        let mut removed = 0;
        for e in walkdir::WalkDir::new(&self.abs).into_iter().flatten() {
            // A symbolic link under a temporary name is removed too (never followed).
            if !e.file_type().is_file() && !e.file_type().is_symlink() {
                continue;
            }
            let name = e.file_name().to_string_lossy();
            if name.starts_with('.')
                && name.ends_with(".tmp")
                && name.contains(&needle)
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
        removed
    }
}

/// A file's identity: its device and inode, symlinks followed. Two paths with one identity are
/// one file, whatever their spelling (`..`, a symbolic link, a hard link).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FileId {
    dev: u64,
    ino: u64,
}

impl FileId {
    /// The identity of the file at `p`, when it exists.
    pub fn of(p: &Path) -> Option<Self> {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(p).ok().map(|m| Self {
            dev: m.dev(),
            ino: m.ino(),
        })
    }
}

/// The files a run reads, by identity, which none of its outputs may be (`docs/safety.md`,
/// "Inputs are never written"): single-file outputs (`--out`, `--junit`, `--colorize`,
/// `--convert`, a preview) are checked against them before anything is written.
#[derive(Debug, Default, Clone)]
pub struct Inputs {
    ids: std::collections::HashMap<FileId, PathBuf>,
}

impl Inputs {
    /// The inputs `paths` (those that exist; a missing one cannot be written over).
    pub fn of<'a>(paths: impl IntoIterator<Item = &'a Path>) -> Self {
        let mut me = Self::default();
        for p in paths {
            me.add(p);
        }
        me
    }

    /// Adds the input `p` (nothing when it does not exist).
    pub fn add(&mut self, p: &Path) {
        if let Some(id) = FileId::of(p) {
            self.ids.entry(id).or_insert_with(|| p.to_path_buf());
        }
    }

    /// Adds every file below `dir` (symlinks followed, as a walk of the tree would read them):
    /// the inputs of a tool that reads a whole tree.
    pub fn add_tree(&mut self, dir: &Path) {
        for e in walkdir::WalkDir::new(dir)
            .follow_links(true)
            .into_iter()
            .flatten()
        {
            if e.file_type().is_file() {
                self.add(e.path());
            }
        }
    }

    /// The input that `output` is, if it is one (by identity).
    pub fn input_at(&self, output: &Path) -> Option<&Path> {
        FileId::of(&resolve_output(output)).and_then(|id| self.ids.get(&id).map(PathBuf::as_path))
    }

    /// [`Inputs::check_output`], except that an input which `ours` recognises as this tool's own
    /// earlier output of the same kind (a report, a manifest) may be replaced: the inputs of a
    /// tool that reads a whole tree ([`Inputs::add_tree`]) include the report it wrote there.
    pub fn check_output_unless(
        &self,
        flag: &str,
        output: &Path,
        ours: impl FnOnce(&Path) -> bool,
    ) -> Result<()> {
        match self.input_at(output) {
            Some(_) if ours(&resolve_output(output)) => Ok(()),
            _ => self.check_output(flag, output),
        }
    }

    /// Refuses `output` (what the flag `flag` names) when it is one of the inputs.
    pub fn check_output(&self, flag: &str, output: &Path) -> Result<()> {
        match self.input_at(output) {
            None => Ok(()),
            Some(input) => Err(Error::config(
                "paths",
                format!(
                    "{flag} would write over the input {} (the same file); inputs are never \
                     written: choose another output path",
                    input.display()
                ),
            )
            .with_problem(crate::error::Problem::OutputIsInput)
            .at(output)),
        }
    }
}

/// The spelling-independent name of an output path that may not exist yet: its directory with
/// symlinks resolved (as far as it exists) and its file name, so `a/../x.png` and `x.png` are
/// one output.
pub fn output_key(p: &Path) -> PathBuf {
    resolve_output(p)
}

/// Where writing `p` lands, as the file system will resolve it once the missing directories
/// are created: each existing prefix with its symlinks and `..` resolved, and below the first
/// missing directory each `..` taking back the component before it (a directory that does not
/// exist yet cannot be a link), so `out/new/../a/k.png` is `out/a/k.png`.
pub fn resolve_output(p: &Path) -> PathBuf {
    let mut cur = if p.is_absolute() {
        PathBuf::from("/")
    } else {
        std::env::current_dir()
            .and_then(std::fs::canonicalize)
            .unwrap_or_default()
    };
    let mut exists = true;
    for c in p.components() {
        match c {
            Component::RootDir | Component::Prefix(_) | Component::CurDir => {}
            Component::ParentDir if exists => {
                cur = std::fs::canonicalize(cur.join("..")).unwrap_or_else(|_| {
                    cur.pop();
                    cur.clone()
                });
            }
            Component::ParentDir => {
                cur.pop();
                exists = cur.exists();
            }
            Component::Normal(n) => {
                cur.push(n);
                if exists || cur.exists() {
                    match std::fs::canonicalize(&cur) {
                        Ok(real) => {
                            cur = real;
                            exists = true;
                        }
                        // A dangling link or a missing name: as spelled from here on.
                        Err(_) => exists = false,
                    }
                }
            }
        }
    }
    cur
}

/// Refuses two sources that map to one output: `outputs` holds (source, output) pairs, a
/// source being an input file or a flag; the error names both sources and the output.
pub fn check_distinct_outputs(outputs: &[(String, PathBuf)]) -> Result<()> {
    let mut seen: std::collections::HashMap<PathBuf, &str> = std::collections::HashMap::new();
    for (source, out) in outputs {
        if let Some(first) = seen.insert(output_key(out), source) {
            return Err(Error::config(
                "paths",
                format!(
                    "{first} and {source} would both be written to this file; nothing was \
                     written (give each its own output name, e.g. with {{stem}} or another \
                     directory)"
                ),
            )
            .with_problem(crate::error::Problem::OutputCollision)
            .at(out));
        }
    }
    Ok(())
}

/// How a source file gets to its name in another tree (a GOAT datapath).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Place {
    /// A symbolic link to the source's resolved path (no bytes copied).
    #[default]
    Symlink,
    /// A hard link (same file system only; no bytes copied).
    Hardlink,
    /// A copy of the bytes.
    Copy,
}

/// Whether `a` and `b` (symlinks followed) are the same file: same device and inode.
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

impl OutDir {
    /// Puts `source` (an input, never opened for writing) at `rel` by `how`, through a
    /// temporary name and a rename like every output. A symbolic link points at the source's
    /// resolved path.
    pub fn place(&self, rel: &Path, source: &Path, how: Place) -> Result<()> {
        let path = self.join(rel)?;
        self.check_parent(&path)?;
        if how == Place::Copy {
            return self.write(rel, &crate::io::read_file(source)?);
        }
        let target = std::fs::canonicalize(source).map_err(|e| Error::io(source, e))?;
        let tmp = crate::io::temp_path(&path, &self.tag);
        let made = match how {
            Place::Symlink => std::os::unix::fs::symlink(&target, &tmp),
            _ => std::fs::hard_link(&target, &tmp),
        };
        made.and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                Error::io(&path, e)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_never_leave_the_output_directory() {
        assert_eq!(output_stem(Path::new("a/./b/c")), Path::new("a/b/c"));
        assert_eq!(
            output_stem(Path::new("/data/x/l")),
            Path::new("_outside/data/x/l")
        );
        assert_eq!(
            output_stem(Path::new("../outside/x")),
            Path::new("_outside/_up/outside/x")
        );
        for p in ["a/b", "_outside/data/x/l", "_outside/_up/outside/x"] {
            assert!(is_plain_relative(Path::new(p)));
        }
        for p in ["/a", "../a", "a/../b", "./a", ""] {
            assert!(!is_plain_relative(Path::new(p)), "{p}");
        }
    }

    #[test]
    fn outputs_resolve_as_the_file_system_will_once_directories_are_made() {
        let t = tempfile::tempdir().unwrap();
        let a = t.path().join("a");
        std::fs::create_dir_all(&a).unwrap();
        std::fs::write(a.join("k.png"), b"input").unwrap();
        std::os::unix::fs::symlink(&a, t.path().join("link")).unwrap();
        let real = std::fs::canonicalize(a.join("k.png")).unwrap();
        for spelling in [
            "nx/../a/k.png",
            "a/../a/k.png",
            "link/k.png",
            "nx/ny/../../link/k.png",
        ] {
            assert_eq!(resolve_output(&t.path().join(spelling)), real, "{spelling}");
        }
        let inputs = Inputs::of([a.join("k.png").as_path()]);
        let e = inputs
            .check_output("--colorize", &t.path().join("nx/../a/k.png"))
            .unwrap_err();
        assert_eq!(e.problem(), Some(crate::error::Problem::OutputIsInput));
        assert!(inputs
            .check_output("--colorize", &t.path().join("nx/k.png"))
            .is_ok());
    }

    #[test]
    fn inputs_outside_the_root_are_refused_unless_allowed() {
        let t = tempfile::tempdir().unwrap();
        let root = t.path().join("root");
        std::fs::create_dir_all(root.join("d")).unwrap();
        std::fs::write(root.join("d/l.pfm"), b"x").unwrap();
        std::fs::write(t.path().join("outside.pfm"), b"x").unwrap();
        std::os::unix::fs::symlink(t.path().join("outside.pfm"), root.join("link.pfm")).unwrap();
        let r = InputRoot::new(&root, false).unwrap();
        assert!(r.resolve(Path::new("d/l.pfm")).is_ok());
        let abs = std::fs::canonicalize(root.join("d/l.pfm")).unwrap();
        assert!(r.resolve(&abs).is_ok());
        assert_eq!(r.relative(&abs), Path::new("d/l.pfm"));
        for bad in ["../outside.pfm", "link.pfm"] {
            let e = r.resolve(Path::new(bad)).unwrap_err();
            assert!(e.to_string().contains("outside the dataset root"), "{e}");
            assert!(e.to_string().contains(bad), "{e}");
        }
        let e = r.resolve(&t.path().join("outside.pfm")).unwrap_err();
        assert!(e.to_string().contains("--allow-outside-root"), "{e}");
        let r = InputRoot::new(&root, true).unwrap();
        assert!(r.resolve(Path::new("../outside.pfm")).is_ok());
    }

    #[test]
    fn a_share_is_locked_and_cleans_only_its_own_temporaries() {
        let t = tempfile::tempdir().unwrap();
        let w0 = OutDir::open(t.path(), "tool", WorkerShare::new(0, 2).unwrap()).unwrap();
        let e = OutDir::open(t.path(), "tool", WorkerShare::new(0, 2).unwrap()).unwrap_err();
        assert!(e.to_string().contains("already running"), "{e}");
        let mine = t.path().join("a/.x.npy.tool-0-of-2.77.0.tmp");
        let theirs = t.path().join("a/.x.npy.tool-1-of-2.78.0.tmp");
        std::fs::create_dir_all(t.path().join("a")).unwrap();
        std::fs::write(&mine, b"").unwrap();
        std::fs::write(&theirs, b"").unwrap();
        drop(w0);
        let w0 = OutDir::open(t.path(), "tool", WorkerShare::new(0, 2).unwrap()).unwrap();
        assert!(!mine.exists());
        assert!(theirs.exists(), "another worker's temporary file is kept");
        // The other share can run at the same time.
        let _w1 = OutDir::open(t.path(), "tool", WorkerShare::new(1, 2).unwrap()).unwrap();
        assert!(w0.join(Path::new("../x")).is_err());
        assert!(w0.join(Path::new("/x")).is_err());
        std::os::unix::fs::symlink("/tmp", t.path().join("escape")).unwrap();
        let e = w0.write(Path::new("escape/x.npy"), b"no").unwrap_err();
        assert!(
            e.to_string().contains("outside the output directory"),
            "{e}"
        );
        w0.write(Path::new("b/x.npy"), b"yes").unwrap();
        assert_eq!(std::fs::read(t.path().join("b/x.npy")).unwrap(), b"yes");
    }
}
