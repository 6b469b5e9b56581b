//! How the report prints numbers: significant digits for text and
//! Markdown, the exact shortest text for CSV and JSON.

/// `x` with `digits` significant digits in scientific notation (Rust's `{:e}`).
pub fn scientific(x: f64, digits: usize) -> String {
    format!("{:.*e}", digits.saturating_sub(1), x)
}

/// `x` with `digits` significant digits: fixed notation for 1e-3 ≤ |x| < 1e5,
/// scientific otherwise.
pub fn significant(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let sci = scientific(x, digits);
    let exponent: i32 = sci
        .rsplit_once('e')
        .and_then(|(_, e)| e.parse().ok())
        .unwrap_or(0);
    if (-3..5).contains(&exponent) {
        let decimals = (digits as i32 - 1 - exponent).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        sci
    }
}

/// [`significant`] without trailing zeros after the decimal point.
pub fn short(x: f64, digits: usize) -> String {
    let s = significant(x, digits);
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The shortest decimal text that reads back as `x` exactly.
pub fn exact(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-4 || x.abs() >= 1e15) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}
