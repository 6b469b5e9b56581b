//! Tables as CSV (RFC 4180): a header of `key [unit]`, then the values as
//! the database holds them, each the shortest text that reads back exactly.

use super::tables::{exact, Table, Value};

fn value(v: &Value) -> String {
    match v {
        Value::Missing | Value::Blank => String::new(),
        Value::Text(s) => s.clone(),
        Value::Int(i) => i.to_string(),
        Value::Real(x) => exact(*x),
    }
}

/// One table as CSV (line ends `\n`, fields quoted only where RFC 4180 needs it).
pub fn table(t: &Table) -> String {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .flexible(true)
        .from_writer(Vec::new());
    let header: Vec<String> = (0..t.columns.len()).map(|c| t.raw_header(c)).collect();
    // Writing to memory cannot fail.
    w.write_record(&header).expect("CSV in memory");
    for r in &t.rows {
        w.write_record(r.iter().map(value)).expect("CSV in memory");
    }
    String::from_utf8(w.into_inner().expect("CSV in memory")).expect("UTF-8 fields")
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
