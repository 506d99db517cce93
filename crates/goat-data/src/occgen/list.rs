//! GOAT's file lists: one line per frame, names GOAT's loaders can read.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::paths::OutDir;

/// A GOAT file list being built: one line per frame, columns separated by single spaces.
#[derive(Default)]
pub(crate) struct GoatList {
    text: String,
    lines: usize,
    /// Frames left out because a name has white space, a control character or is not UTF-8.
    pub refused: usize,
}

impl GoatList {
    /// Adds a frame's line. Names with white space (which GOAT's loaders split lines on), control
    /// characters (a NUL from a manifest) or that are not UTF-8 are refused with a message naming
    /// the file (quoted, escaped), added to `errors`.
    pub(crate) fn push(&mut self, cols: &[PathBuf], errors: &mut Vec<String>) {
        let mut line = Vec::with_capacity(cols.len());
        for n in cols {
            // A name that is not UTF-8 would be listed as another name; a control character
            // (NUL, a newline) would break the line for every reader.
            let why = match n.to_str() {
                None => Some("is not UTF-8"),
                Some(s) if s.chars().any(char::is_control) => Some("has a control character"),
                Some(s) if s.chars().any(char::is_whitespace) => Some("has white space"),
                Some(_) => None,
            };
            if let Some(why) = why {
                self.refused += 1;
                errors.push(format!(
                    "{:?}: the name {why}, which GOAT's file lists cannot hold (their loaders \
                     split lines on white space): left out of the list (its masks are written)",
                    n.as_os_str()
                ));
                return;
            }
            line.push(n.to_string_lossy().into_owned());
        }
        self.text += &line.join(" ");
        self.text.push('\n');
        self.lines += 1;
    }

    /// Lines so far.
    pub(crate) fn lines(&self) -> usize {
        self.lines
    }

    /// Writes the list as `name` under the output directory; returns the name.
    pub(crate) fn write(&self, out: &OutDir, name: &Path) -> Result<PathBuf> {
        out.write(name, self.text.as_bytes())?;
        Ok(name.to_path_buf())
    }
}
