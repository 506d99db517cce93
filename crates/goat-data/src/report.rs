//! Tabular reports rendered to bytes: a human table, CSV, Markdown or JSON from one value.

use serde::Serialize;

/// A table of named rows of optional numbers (None = not defined, e.g. no pixel evaluated).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Table {
    /// Column names (the first column, the row name, is implicit).
    pub columns: Vec<String>,
    /// Rows: name and one value per column.
    pub rows: Vec<(String, Vec<Option<f64>>)>,
}

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Aligned text for terminals.
    Text,
    /// Comma-separated values with a header line.
    Csv,
    /// A GitHub Markdown table.
    Markdown,
    /// `{"columns": [...], "rows": [{"name": ..., "COLUMN": value, ...}]}`: a value is a
    /// number, `null` where not defined, or `"inf"`/`"-inf"`/`"nan"` where it overflowed.
    Json,
}

fn cell(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.4}"))
}

impl Table {
    /// A table with these columns.
    pub fn new(columns: &[&str]) -> Self {
        Self {
            columns: columns.iter().map(|c| c.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row (must have one value per column).
    pub fn push(&mut self, name: impl Into<String>, values: Vec<Option<f64>>) {
        debug_assert_eq!(values.len(), self.columns.len());
        self.rows.push((name.into(), values));
    }

    /// Renders the table.
    pub fn render(&self, format: Format) -> Vec<u8> {
        let mut out = String::new();
        match format {
            Format::Text => {
                let name_w = self
                    .rows
                    .iter()
                    .map(|r| r.0.len())
                    .max()
                    .unwrap_or(0)
                    .max(5);
                let widths: Vec<usize> = self.columns.iter().map(|c| c.len().max(9)).collect();
                out += &format!("{:<name_w$}", "frame");
                for (c, w) in self.columns.iter().zip(&widths) {
                    out += &format!("  {c:>w$}");
                }
                out.push('\n');
                for (name, vals) in &self.rows {
                    out += &format!("{name:<name_w$}");
                    for (v, w) in vals.iter().zip(&widths) {
                        out += &format!("  {:>w$}", cell(*v));
                    }
                    out.push('\n');
                }
            }
            Format::Csv => {
                out += "frame";
                for c in &self.columns {
                    out += &format!(",{c}");
                }
                out.push('\n');
                for (name, vals) in &self.rows {
                    out += &csv_field(name);
                    for v in vals {
                        out += &format!(",{}", v.map_or(String::new(), |v| v.to_string()));
                    }
                    out.push('\n');
                }
            }
            Format::Markdown => {
                out += "| frame |";
                for c in &self.columns {
                    out += &format!(" {c} |");
                }
                out += "\n|---|";
                out += &"---:|".repeat(self.columns.len());
                out.push('\n');
                for (name, vals) in &self.rows {
                    out += &format!("| {} |", name.replace('|', "\\|"));
                    for v in vals {
                        out += &format!(" {} |", cell(*v));
                    }
                    out.push('\n');
                }
            }
            Format::Json => {
                let rows: Vec<serde_json::Value> = self
                    .rows
                    .iter()
                    .map(|(name, vals)| {
                        let mut m = serde_json::Map::new();
                        m.insert("name".into(), name.clone().into());
                        for (c, v) in self.columns.iter().zip(vals) {
                            m.insert(c.clone(), json_cell(*v));
                        }
                        serde_json::Value::Object(m)
                    })
                    .collect();
                let doc = serde_json::json!({"columns": self.columns, "rows": rows});
                out = serde_json::to_string_pretty(&doc).expect("serialisable");
                out.push('\n');
            }
        }
        out.into_bytes()
    }
}

/// A value in the JSON form: a number; `null` where it is not defined (no pixel evaluated);
/// and, since JSON has no number for them, the strings `"inf"`, `"-inf"` or `"nan"` for a value
/// that overflowed (an error too large for `f64`), so a reader can tell the two apart.
fn json_cell(v: Option<f64>) -> serde_json::Value {
    match v {
        None => serde_json::Value::Null,
        Some(v) if v.is_finite() => v.into(),
        Some(v) if v.is_nan() => "nan".into(),
        Some(v) if v > 0.0 => "inf".into(),
        Some(_) => "-inf".into(),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_every_format() {
        let mut t = Table::new(&["epe", "bad1"]);
        t.push("a,b", vec![Some(1.5), None]);
        let csv = String::from_utf8(t.render(Format::Csv)).unwrap();
        assert_eq!(csv, "frame,epe,bad1\n\"a,b\",1.5,\n");
        let md = String::from_utf8(t.render(Format::Markdown)).unwrap();
        assert!(md.contains("| a,b | 1.5000 | - |"), "{md}");
        let json: serde_json::Value = serde_json::from_slice(&t.render(Format::Json)).unwrap();
        assert_eq!(json["rows"][0]["epe"], 1.5);
        assert!(json["rows"][0]["bad1"].is_null());
        let text = String::from_utf8(t.render(Format::Text)).unwrap();
        assert!(text.lines().nth(1).unwrap().contains("1.5000"), "{text}");
    }

    /// An error that overflowed to infinity is not written as `null` ("not applicable").
    #[test]
    fn json_tells_overflow_from_not_applicable() {
        let mut t = Table::new(&["epe", "rms", "bad1", "x"]);
        t.push(
            "a",
            vec![
                Some(f64::INFINITY),
                Some(f64::NEG_INFINITY),
                None,
                Some(f64::NAN),
            ],
        );
        let json: serde_json::Value = serde_json::from_slice(&t.render(Format::Json)).unwrap();
        let row = &json["rows"][0];
        assert_eq!(
            (&row["epe"], &row["rms"], &row["x"]),
            (&"inf".into(), &"-inf".into(), &"nan".into())
        );
        assert!(row["bad1"].is_null());
    }
}
