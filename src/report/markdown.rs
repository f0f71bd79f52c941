//! The document's pieces: numbers as table cells, names as markdown text,
//! tables, image links and the charts' files.

use std::fmt::Write as _;

/// Charts live here, relative to the run directory.
const CHART_DIR: &str = "charts";

/// A chart's file, relative to the run directory.
pub(super) fn chart_path(name: &str) -> String {
    format!("{CHART_DIR}/{name}.png")
}

/// File-name stem of a cycle spec (`nedc*5` → `nedcx5`, `a+b` → `a-b`).
pub fn file_stem(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '*' => 'x',
            c if c.is_ascii_alphanumeric() || c == '-' || c == '_' => c,
            _ => '-',
        })
        .collect()
}

/// A name as markdown text (`nedc*5` must not start emphasis).
pub(super) fn md_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if matches!(c, '*' | '_' | '|' | '`' | '[' | ']') {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// A number with `p` decimals, `—` where it is missing or not finite.
pub(super) fn f(x: Option<f64>, p: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".to_string(), |v| format!("{v:.p$}"))
}

/// A number with its sign and `p` decimals, `—` where it is missing or not finite.
pub(super) fn signed(x: Option<f64>, p: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("—".to_string(), |v| format!("{v:+.p$}"))
}

/// A markdown table: the head, its rule, the rows, and a blank line after.
pub(super) fn table(out: &mut String, head: &[String], rows: &[Vec<String>]) {
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    out.push_str(&line(head));
    out.push_str(&line(&vec!["---".to_string(); head.len()]));
    for r in rows {
        out.push_str(&line(r));
    }
    out.push('\n');
}

/// A markdown image link, as its own paragraph.
pub(super) fn image(out: &mut String, alt: &str, file: &str) {
    let _ = writeln!(out, "![{alt}]({file})\n");
}
