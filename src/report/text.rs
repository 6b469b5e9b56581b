//! The report for the terminal: aligned tables, a compact heat map of the
//! sensitivity map, the grid as a 2D map.

use super::data::ReportData;
use super::layout::{self, HeatMap};
use super::tables::{self, display, exact, short, Kind, Table, Value};

/// At most this many rows of a time series are printed (evenly spaced).
const SERIES_ROWS: usize = 25;

fn is_numeric(kind: Kind, v: &Value) -> bool {
    matches!(v, Value::Int(_) | Value::Real(_) | Value::Missing) && kind != Kind::Text
}

fn width(s: &str) -> usize {
    s.chars().count()
}

fn pad(s: &str, w: usize, right: bool) -> String {
    let fill = " ".repeat(w.saturating_sub(width(s)));
    if right {
        format!("{fill}{s}")
    } else {
        format!("{s}{fill}")
    }
}

/// Lay out `cells` (first row the header) in aligned columns; `right[c]`
/// right-aligns column c; a `None` row is a rule.
fn grid_lines(rows: &[Option<Vec<String>>], right: &[bool]) -> String {
    let n = right.len();
    let mut widths = vec![0; n];
    for r in rows.iter().flatten() {
        for (c, s) in r.iter().enumerate() {
            widths[c] = widths[c].max(width(s));
        }
    }
    let total = widths.iter().sum::<usize>() + 2 * n.saturating_sub(1);
    let mut out = String::new();
    for r in rows {
        match r {
            None => out.push_str(&"-".repeat(total)),
            Some(cells) => {
                let line: Vec<String> = cells
                    .iter()
                    .enumerate()
                    .map(|(c, s)| pad(s, widths[c], right[c]))
                    .collect();
                out.push_str(line.join("  ").trim_end());
            }
        }
        out.push('\n');
    }
    out
}

/// A table as aligned text: title, notes, header, rows, and the footer under a rule.
pub fn table(t: &Table) -> String {
    table_rows(t, &(0..t.rows.len()).collect::<Vec<_>>())
}

/// [`table`] with only the rows `keep`.
fn table_rows(t: &Table, keep: &[usize]) -> String {
    let shown = t.shown_columns();
    let mut out = format!("{}\n", t.title);
    for n in &t.notes {
        out.push_str(&format!("  {n}\n"));
    }
    if t.rows.is_empty() {
        out.push_str("  (no rows)\n");
        return out;
    }
    let right: Vec<bool> = shown
        .iter()
        .map(|&c| is_numeric(t.columns[c].kind, &t.rows[0][c]))
        .collect();
    let mut rows = vec![Some(
        shown
            .iter()
            .map(|&c| t.columns[c].header.clone())
            .collect::<Vec<_>>(),
    )];
    rows.push(None);
    let cells = |r: &Vec<Value>| -> Vec<String> {
        shown
            .iter()
            .map(|&c| display(t.columns[c].kind, &r[c]))
            .collect()
    };
    rows.extend(keep.iter().map(|&k| Some(cells(&t.rows[k]))));
    if !t.footer.is_empty() {
        rows.push(None);
        rows.extend(t.footer.iter().map(|r| Some(cells(r))));
    }
    out.push_str(&grid_lines(&rows, &right));
    out
}

/// The compact heat map of the one-at-a-time effects.
pub fn heat_map(data: &ReportData) -> String {
    let map = HeatMap::of(data);
    let mut out = String::from(
        "Sensitivity map: ΔF/F [%] of <F> from the base run, coefficient levels × V0 [mm/s]\n",
    );
    out.push_str(&format!("  {}\n", tables::heat_legend()));
    out.push_str(&format!("  {}\n", tables::noise_rule()));
    let mut header = vec!["V0 [mm/s]".to_string()];
    header.extend(map.columns.iter().map(|c| c.label.clone()));
    let mut base = vec!["base <F> [N]".to_string()];
    base.extend(map.columns.iter().map(|c| {
        c.base
            .map(|e| display(Kind::Force, &Value::Real(e.base_drag_mean)))
            .unwrap_or_else(|| "—".into())
    }));
    let mut rows = vec![Some(header), Some(base), None];
    for r in &map.rows {
        let mut cells = vec![r.label.clone()];
        for c in &map.columns {
            let cell = map
                .cell(r, c)
                .map(|e| {
                    format!(
                        "{:<4}{:>6}",
                        tables::heat_mark(e.relative_change, e.verdict),
                        display(Kind::Percent, &Value::Real(e.relative_change))
                    )
                })
                .unwrap_or_else(|| "—".into());
            cells.push(cell);
        }
        rows.push(Some(cells));
    }
    let mut right = vec![true; map.columns.len() + 1];
    right[0] = false;
    out.push_str(&grid_lines(&rows, &right));
    out
}

/// The grid of ⟨F⟩ as 2D maps, one per numerics and V0 (two grid axes only).
pub fn grid_maps(data: &ReportData) -> String {
    let Some(maps) = layout::grid_maps(data) else {
        return String::new();
    };
    let mut out = String::new();
    for map in maps {
        let (row_axis, col_axis) = (map.row_axis, map.col_axis);
        out.push_str(&format!(
            "Grid map of <F> [N] at V0 = {} mm/s ({} contact law, dt = {} s): rows {row_axis}, columns {col_axis}\n",
            short(map.v0_mm_s, 6),
            map.numerics.law,
            exact(map.numerics.dt)
        ));
        let mut header = vec![format!("{row_axis} \\ {col_axis}")];
        header.extend(map.col_values.iter().map(|v| exact(*v)));
        let mut rows = vec![Some(header), None];
        for r in &map.row_values {
            let mut line = vec![exact(*r)];
            for c in &map.col_values {
                let v = map
                    .cell(*r, *c)
                    .map(|g| display(Kind::Force, &Value::Real(g.stats.drag_mean)))
                    .unwrap_or_else(|| "—".into());
                line.push(v);
            }
            rows.push(Some(line));
        }
        let mut right = vec![true; map.col_values.len() + 1];
        right[0] = false;
        out.push_str(&grid_lines(&rows, &right));
        out.push('\n');
    }
    out
}

/// The campaign's heading lines.
pub fn heading(data: &ReportData) -> String {
    let c = &data.campaign;
    let mut out = format!("grainsweep report: campaign '{}' ({})\n", c.name, c.db_name);
    if !c.description.is_empty() {
        out.push_str(&format!("  {}\n", c.description));
    }
    let speeds: Vec<String> = c.velocities.iter().map(|v| short(v * 1e3, 6)).collect();
    let seeds: Vec<String> = c.seeds.iter().map(|s| s.to_string()).collect();
    let numerics: Vec<String> = c
        .numerics
        .iter()
        .map(|n| format!("{} law, dt = {} s", n.law, exact(n.dt)))
        .collect();
    out.push_str(&format!(
        "  scene {}, {} grains, travel {} mm; V0 = {} mm/s; seeds {}; {}\n",
        c.scene,
        c.grains,
        short(c.travel * 1e3, 6),
        speeds.join(", "),
        seeds.join(", "),
        numerics.join("; ")
    ));
    let states: Vec<String> = data
        .states
        .iter()
        .map(|s| format!("{} {}", s.jobs, s.state))
        .collect();
    let total: i64 = data.states.iter().map(|s| s.jobs).sum();
    out.push_str(&format!("  {total} jobs: {}\n", states.join(", ")));
    if !c.other_campaigns.is_empty() {
        out.push_str(&format!(
            "  the database also holds: {} (choose with --campaign)\n",
            c.other_campaigns.join(", ")
        ));
    }
    out
}

/// The whole report for the terminal.
pub fn render(data: &ReportData) -> String {
    let mut parts = vec![heading(data)];
    let progress = tables::progress_lines(data);
    if !progress.is_empty() {
        parts.push(progress);
    }
    let fv = tables::force_velocity(data);
    parts.push(table(&fv));
    if !data.effects.is_empty() {
        parts.push(heat_map(data));
        parts.push(table(&tables::tornado(data)));
    }
    if !data.grid.is_empty() {
        let maps = grid_maps(data);
        if maps.is_empty() {
            parts.push(table(&tables::grid(data)));
        } else {
            parts.push(maps.trim_end().to_string() + "\n");
        }
    }
    if data.accuracy.is_some() {
        parts.push(table(&tables::accuracy(data)));
    }
    if !data.stability.is_empty() {
        parts.push(table(&tables::stability(data)));
    }
    if !data.variants.is_empty() {
        parts.push(table(&tables::variants(data)));
    }
    if data.series_asked {
        for s in &data.series {
            let t = tables::series(s);
            let keep = layout::series_rows(t.rows.len(), SERIES_ROWS);
            let mut text = table_rows(&t, &keep);
            if keep.len() < t.rows.len() {
                text.push_str(&format!(
                    "  ({} of {} samples shown; --format csv or --out gives them all)\n",
                    keep.len(),
                    t.rows.len()
                ));
            }
            parts.push(text);
        }
    } else if !data.series.is_empty() {
        parts.push(
            "Time series: `--job ID` or `--v0-mm-s V` prints one; `--out DIR` plots those of the base jobs.\n"
                .to_string(),
        );
    }
    if !data.missing.is_empty() {
        parts.push(table(&tables::missing(data)));
    }
    if !data.failures.is_empty() {
        parts.push(table(&tables::failures(data)));
    }
    parts.join("\n")
}
