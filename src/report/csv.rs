//! Tables as CSV (RFC 4180): a header of `key [unit]`, then the values as
//! the database holds them, each the shortest text that reads back exactly.

use super::tables::{exact, Table, Value};

fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn value(v: &Value) -> String {
    match v {
        Value::Missing | Value::Blank => String::new(),
        Value::Text(s) => field(s),
        Value::Int(i) => i.to_string(),
        Value::Real(x) => exact(*x),
    }
}

/// One table as CSV (CRLF line ends are not used: `\n`).
pub fn table(t: &Table) -> String {
    let header: Vec<String> = (0..t.columns.len())
        .map(|c| field(&t.raw_header(c)))
        .collect();
    let mut out = header.join(",");
    out.push('\n');
    for r in &t.rows {
        let cells: Vec<String> = r.iter().map(value).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Several tables in one stream: each preceded by a `# name: title` line
/// and followed by a blank line.
pub fn tables(ts: &[Table]) -> String {
    let mut out = String::new();
    for t in ts {
        out.push_str(&format!("# {}: {}\n", t.name, t.title));
        out.push_str(&table(t));
        out.push('\n');
    }
    out
}
