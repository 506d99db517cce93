//! What a validation finds and how it is rendered: issues, their severities, and the report as
//! text or JUnit XML (JSON by serde).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::manifest::Entry;

/// How bad an issue is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Suspicious but usable (negative values, unexpected counts).
    Warning,
    /// The sample cannot be used as it is.
    Error,
}

/// One finding.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Issue {
    /// Severity.
    pub severity: Severity,
    /// Stable kind, e.g. `missing-file`, `pfm-length`, `all-negative`.
    pub kind: &'static str,
    /// The sample's key (None for dataset-level issues).
    pub key: Option<String>,
    /// The file concerned.
    pub path: Option<PathBuf>,
    /// What is wrong, with the offending value.
    pub message: String,
}

/// The outcome of a validation.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Samples checked.
    pub samples: usize,
    /// Files checked (present or not).
    pub files: usize,
    /// Errors found.
    pub errors: usize,
    /// Warnings found.
    pub warnings: usize,
    /// Every issue, samples in manifest order, then dataset-level ones.
    pub issues: Vec<Issue>,
    /// Sample counts per (dataset, split).
    pub counts: BTreeMap<String, usize>,
}

/// `s` escaped for XML text and attributes. Characters XML 1.0 cannot hold at all (control
/// characters other than tab, newline and carriage return, which a manifest key may carry) are
/// written as `\u{..}`, so the report stays well-formed.
fn xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out += "&amp;",
            '<' => out += "&lt;",
            '>' => out += "&gt;",
            '"' => out += "&quot;",
            '\t' | '\n' | '\r' => out.push(c),
            c if c.is_control() || matches!(c, '\u{fffe}' | '\u{ffff}') => {
                out += &c.escape_unicode().to_string();
            }
            c => out.push(c),
        }
    }
    out
}

/// Whether `path` holds a JUnit report as goat-validate writes one (so a rerun may replace it).
pub fn is_junit_report(path: &Path) -> bool {
    let small = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file() && m.len() < 1 << 30);
    small
        && std::fs::read(path).is_ok_and(|b| {
            let needle: &[u8] = b"<testsuite name=\"goat-validate\"";
            b.starts_with(b"<?xml") && b.windows(needle.len()).any(|w| w == needle)
        })
}

/// `s` for a terminal: control characters (a file name may carry ESC sequences that would
/// recolour or rewrite the terminal, or NUL) are written as `\u{..}`.
fn printable(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.chars().any(char::is_control) {
        return s.into();
    }
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect::<String>()
        .into()
}

impl Report {
    /// A human summary (control characters of names and messages escaped as `\u{..}`).
    pub fn render_text(&self) -> String {
        let mut s = String::new();
        for i in &self.issues {
            let sev = match i.severity {
                Severity::Error => "error",
                Severity::Warning => "warning",
            };
            let place = match (&i.key, &i.path) {
                (_, Some(p)) => format!("{}: ", p.display()),
                (Some(k), None) => format!("{k}: "),
                _ => String::new(),
            };
            s += &format!(
                "{sev}[{}]: {}{}\n",
                i.kind,
                printable(&place),
                printable(&i.message)
            );
        }
        for (k, n) in &self.counts {
            s += &format!("  {}: {n} samples\n", printable(k));
        }
        s += &format!(
            "goat-validate: {} samples, {} files: {} errors, {} warnings\n",
            self.samples, self.files, self.errors, self.warnings
        );
        s
    }

    /// JUnit XML: one test case per sample (failing on its issues at or above `fail_on`), plus
    /// one for the dataset-level checks.
    pub fn render_junit(&self, entries: &[Entry], fail_on: Severity) -> String {
        let mut by_key: HashMap<Option<&str>, Vec<&Issue>> = HashMap::new();
        for i in &self.issues {
            by_key.entry(i.key.as_deref()).or_default().push(i);
        }
        let failing = |v: &[&Issue]| v.iter().filter(|i| i.severity >= fail_on).count();
        let mut cases = String::new();
        let mut failures = 0;
        let mut case = |name: &str, issues: &[&Issue]| {
            let f = failing(issues);
            cases += &format!(
                "    <testcase classname=\"goat-validate\" name=\"{}\">\n",
                xml(name)
            );
            if f > 0 {
                failures += 1;
                let msg: Vec<String> = issues
                    .iter()
                    .filter(|i| i.severity >= fail_on)
                    .map(|i| format!("[{}] {}", i.kind, i.message))
                    .collect();
                cases += &format!(
                    "      <failure message=\"{}\">{}</failure>\n",
                    xml(&msg[0]),
                    xml(&msg.join("\n"))
                );
            }
            let other: Vec<String> = issues
                .iter()
                .filter(|i| i.severity < fail_on)
                .map(|i| format!("[{}] {}", i.kind, i.message))
                .collect();
            if !other.is_empty() {
                cases += &format!(
                    "      <system-out>{}</system-out>\n",
                    xml(&other.join("\n"))
                );
            }
            cases += "    </testcase>\n";
        };
        for e in entries {
            case(
                &e.key,
                by_key.get(&Some(e.key.as_str())).map_or(&[][..], |v| v),
            );
        }
        case("dataset", by_key.get(&None).map_or(&[][..], |v| v));
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"goat-validate\" tests=\"{}\" failures=\"{failures}\">\n{cases}  </testsuite>\n</testsuites>\n",
            entries.len() + 1
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_report_escapes_terminal_control_characters() {
        let r = Report {
            samples: 1,
            files: 1,
            errors: 1,
            warnings: 0,
            issues: vec![Issue {
                severity: Severity::Error,
                kind: "unreadable",
                key: Some("k".into()),
                path: Some(PathBuf::from("a\u{1b}[31mred\0.png")),
                message: "bad \u{1b}]0;title\u{7}".into(),
            }],
            counts: BTreeMap::from([("x\u{1b}/-".to_string(), 1)]),
        };
        let t = r.render_text();
        assert!(!t.chars().any(|c| c.is_control() && c != '\n'), "{t:?}");
        assert!(t.contains("a\\u{1b}[31mred\\u{0}.png"), "{t}");
        assert!(t.contains("x\\u{1b}/-: 1 samples"), "{t}");
    }
}
