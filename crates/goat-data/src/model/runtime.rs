//! Finding and loading the ONNX Runtime library.
//!
//! `ort` is built with `load-dynamic`: nothing is linked at build time (its default download of
//! binaries cannot work offline), and the shared library is opened at run time. It is looked
//! for, in order: an explicit path (`--ort-lib`), `ORT_DYLIB_PATH`, the project's `.ort/` (where
//! `tools/setup_ort.sh` installs the `onnxruntime` wheel with pip), and an installed Python
//! `onnxruntime` package. Loading goes through `ort::init_from`, whose failures are errors, so
//! a missing or too old library is one clear message with the install command, never a panic.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The command that installs the runtime where it is found.
pub const INSTALL_HINT: &str =
    "install it with `bash tools/setup_ort.sh` (pip installs the onnxruntime wheel into .ort/), \
     or point --ort-lib / ORT_DYLIB_PATH at libonnxruntime.so";

/// The execution provider sessions run on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Provider {
    /// ONNX Runtime's CPU kernels.
    #[default]
    Cpu,
    /// NVIDIA CUDA (needs the `onnxruntime-gpu` wheel, CUDA 12 and cuDNN 9 on the machine).
    Cuda,
}

fn lib_names() -> &'static [&'static str] {
    if cfg!(target_os = "windows") {
        &["onnxruntime.dll"]
    } else if cfg!(target_os = "macos") {
        &["libonnxruntime.dylib"]
    } else {
        &["libonnxruntime.so"]
    }
}

/// The library file inside an installed `onnxruntime` package directory (`.../onnxruntime`),
/// e.g. `capi/libonnxruntime.so.1.32.0`.
fn lib_in_package(pkg: &Path) -> Option<PathBuf> {
    let capi = pkg.join("capi");
    let mut found: Vec<PathBuf> = std::fs::read_dir(&capi)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| lib_names().iter().any(|l| n.starts_with(l)))
        })
        .collect();
    // The fully versioned name sorts last; any of them is the same library.
    found.sort();
    found.pop()
}

/// `.ort/onnxruntime` in `dir` or any of its ancestors.
fn project_ort(dir: &Path) -> Option<PathBuf> {
    dir.ancestors()
        .map(|d| d.join(".ort").join("onnxruntime"))
        .find_map(|pkg| lib_in_package(&pkg))
}

/// The `onnxruntime` package of `GOAT_PYTHON` (the interpreter the Python package's console
/// scripts run in), else of `python3` on `PATH`.
fn python_package() -> Option<PathBuf> {
    let python = std::env::var_os("GOAT_PYTHON")
        .filter(|p| !p.is_empty())
        .unwrap_or_else(|| "python3".into());
    let out = std::process::Command::new(python)
        .args([
            "-c",
            "import os, onnxruntime; print(os.path.dirname(onnxruntime.__file__))",
        ])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let dir = String::from_utf8(out.stdout).ok()?;
    lib_in_package(Path::new(dir.trim()))
}

/// Where the runtime library is, in the documented order, with the places tried on failure.
pub fn find_library(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = explicit {
        // Absolute, so that ort never resolves it against the executable's directory.
        return if p.is_file() {
            std::fs::canonicalize(p).map_err(|e| Error::io(p, e))
        } else {
            Err(Error::config(
                "onnxruntime",
                format!("--ort-lib {} is not a file; {INSTALL_HINT}", p.display()),
            ))
        };
    }
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            std::fs::canonicalize(&p).map_err(|e| Error::io(&p, e))
        } else {
            Err(Error::config(
                "onnxruntime",
                format!(
                    "ORT_DYLIB_PATH={} is not a file; {INSTALL_HINT}",
                    p.display()
                ),
            ))
        };
    }
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf));
    let cwd = std::env::current_dir().ok();
    for dir in [exe_dir, cwd].into_iter().flatten() {
        if let Some(p) = project_ort(&dir) {
            return Ok(p);
        }
    }
    python_package().ok_or_else(|| {
        Error::config(
            "onnxruntime",
            format!(
                "ONNX Runtime library not found (tried --ort-lib, ORT_DYLIB_PATH, .ort/ beside the \
                 executable and the working directory, python3's onnxruntime package); {INSTALL_HINT}"
            ),
        )
    })
}

#[cfg(feature = "onnx")]
static ENVIRONMENT: std::sync::OnceLock<
    std::result::Result<(PathBuf, ort::environment::Environment), String>,
> = std::sync::OnceLock::new();

/// Loads the runtime (once per process) and returns its environment and library path.
///
/// The first call decides the library; later calls with another path get the first one (ONNX
/// Runtime cannot be loaded twice into a process).
#[cfg(feature = "onnx")]
pub fn environment(
    explicit: Option<&Path>,
) -> Result<&'static (PathBuf, ort::environment::Environment)> {
    let r = ENVIRONMENT.get_or_init(|| {
        let path = find_library(explicit).map_err(|e| e.to_string())?;
        let builder = ort::init_from(&path).map_err(|e| {
            format!(
                "onnxruntime: cannot load {}: {e}; {INSTALL_HINT}",
                path.display()
            )
        })?;
        let env = builder
            .with_name("goat-data")
            .build()
            .map_err(|e| format!("onnxruntime: {}: {e}", path.display()))?;
        Ok((path, env))
    });
    r.as_ref().map_err(|m| {
        Error::config(
            "onnxruntime",
            m.trim_start_matches("onnxruntime: ").to_string(),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_project_ort_directory_is_found_from_below() {
        let tmp = tempfile::tempdir().unwrap();
        let capi = tmp.path().join(".ort/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        let deep = tmp.path().join("target/release");
        std::fs::create_dir_all(&deep).unwrap();
        assert_eq!(project_ort(&deep), None, "no library yet");
        std::fs::write(capi.join("libonnxruntime_providers_shared.so"), b"").unwrap();
        std::fs::write(capi.join(format!("{}.1.32.0", lib_names()[0])), b"").unwrap();
        let found = project_ort(&deep).unwrap();
        assert_eq!(
            found.file_name().unwrap().to_string_lossy(),
            format!("{}.1.32.0", lib_names()[0])
        );
    }

    #[test]
    fn an_explicit_path_that_is_not_a_file_names_the_install_command() {
        let e = find_library(Some(Path::new("/no/such/libonnxruntime.so"))).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("/no/such/libonnxruntime.so is not a file"),
            "{m}"
        );
        assert!(m.contains("tools/setup_ort.sh"), "{m}");
    }
}
