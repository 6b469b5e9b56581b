//! The report as Markdown: the tables as Markdown tables, the heat map with
//! its marks, and links to the SVG plots and the CSV/JSON files when the
//! report is written to a directory.

use super::data::ReportData;
use super::layout::{self, HeatMap};
use super::plots::Plot;
use super::tables::{self, display, exact, short, Kind, Table, Value};

/// Text for Markdown: ⟨F⟩-style brackets, and the characters Markdown would
/// take for syntax escaped.
pub fn escape(s: &str) -> String {
    let s = s
        .replace("<F>", "⟨F⟩")
        .replace("<Z>", "⟨Z⟩")
        .replace("<ρ>", "⟨ρ⟩");
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '\\' | '_' | '*' | '|' => {
                out.push('\\');
                out.push(ch);
            }
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\n' => out.push(' '),
            _ => out.push(ch),
        }
    }
    out
}

fn row(cells: &[String]) -> String {
    format!("| {} |\n", cells.join(" | "))
}

fn rule(right: &[bool]) -> String {
    let cells: Vec<String> = right
        .iter()
        .map(|&r| if r { "---:".into() } else { "---".into() })
        .collect();
    row(&cells)
}

/// A table in Markdown, with its notes as a list above it; `keep` selects rows.
pub fn table_rows(t: &Table, keep: &[usize]) -> String {
    let mut out = String::new();
    for n in &t.notes {
        out.push_str(&format!("- {}\n", escape(n)));
    }
    if !t.notes.is_empty() {
        out.push('\n');
    }
    if t.rows.is_empty() {
        out.push_str("(no rows)\n");
        return out;
    }
    let shown = t.shown_columns();
    let right: Vec<bool> = shown
        .iter()
        .map(|&c| t.columns[c].kind != Kind::Text)
        .collect();
    let header: Vec<String> = shown
        .iter()
        .map(|&c| escape(&t.columns[c].header))
        .collect();
    out.push_str(&row(&header));
    out.push_str(&rule(&right));
    let cells = |r: &Vec<Value>, bold: bool| -> Vec<String> {
        shown
            .iter()
            .map(|&c| {
                let s = escape(&display(t.columns[c].kind, &r[c]));
                if bold && !s.is_empty() {
                    format!("**{s}**")
                } else {
                    s
                }
            })
            .collect()
    };
    for &k in keep {
        out.push_str(&row(&cells(&t.rows[k], false)));
    }
    for f in &t.footer {
        out.push_str(&row(&cells(f, true)));
    }
    out
}

/// A whole table in Markdown.
pub fn table(t: &Table) -> String {
    table_rows(t, &(0..t.rows.len()).collect::<Vec<_>>())
}

fn figure(plots: &[Plot], file: &str) -> String {
    match plots.iter().find(|p| p.file == file) {
        Some(p) => format!("\n![{}]({})\n", escape(&p.title), p.file),
        None => String::new(),
    }
}

/// The heat map as a Markdown table: marks and ΔF/F [%] per level and V0.
fn heat_map(data: &ReportData) -> String {
    let map = HeatMap::of(data);
    let mut out = format!(
        "- {}\n- {}\n\n",
        escape(&tables::heat_legend()),
        escape(&tables::noise_rule())
    );
    let mut header = vec!["ΔF/F [%] at V0 [mm/s]".to_string()];
    header.extend(map.columns.iter().map(|c| escape(&c.label)));
    out.push_str(&row(&header));
    let mut right = vec![true; map.columns.len() + 1];
    right[0] = false;
    out.push_str(&rule(&right));
    let mut base = vec![escape("base <F> [N]")];
    base.extend(map.columns.iter().map(|c| {
        c.base
            .map(|e| display(Kind::Force, &Value::Real(e.base_drag_mean)))
            .unwrap_or_else(|| "—".into())
    }));
    out.push_str(&row(&base));
    for r in &map.rows {
        let mut cells = vec![escape(&r.label)];
        for c in &map.columns {
            let cell = map
                .cell(r, c)
                .map(|e| {
                    escape(&format!(
                        "{} {}",
                        tables::heat_mark(e.relative_change, e.verdict),
                        display(Kind::Percent, &Value::Real(e.relative_change))
                    ))
                })
                .unwrap_or_else(|| "—".into());
            cells.push(cell);
        }
        out.push_str(&row(&cells));
    }
    out
}

/// The grid maps: one Markdown table per numerics and V0 (two axes), else the list.
fn grid_maps(data: &ReportData) -> String {
    let Some(maps) = layout::grid_maps(data) else {
        return table(&tables::grid(data));
    };
    let mut out = String::new();
    for map in maps {
        let (row_axis, col_axis) = (map.row_axis, map.col_axis);
        out.push_str(&format!(
            "⟨F⟩ [N] at V0 = {} mm/s ({} contact law, dt = {} s):\n\n",
            short(map.v0_mm_s, 6),
            escape(&map.numerics.law),
            exact(map.numerics.dt)
        ));
        let mut header = vec![escape(&format!("{row_axis} \\ {col_axis}"))];
        header.extend(map.col_values.iter().map(|c| exact(*c)));
        out.push_str(&row(&header));
        out.push_str(&rule(&vec![true; map.col_values.len() + 1]));
        for r in &map.row_values {
            let mut line = vec![exact(*r)];
            for c in &map.col_values {
                line.push(
                    map.cell(*r, *c)
                        .map(|g| display(Kind::Force, &Value::Real(g.stats.drag_mean)))
                        .unwrap_or_else(|| "—".into()),
                );
            }
            out.push_str(&row(&line));
        }
        out.push('\n');
    }
    out
}

/// The report in Markdown. `plots` are the SVG files written beside it
/// (none when printing to the terminal), `files` the CSV/JSON stems.
pub fn render(data: &ReportData, plots: &[Plot], files: &[String]) -> String {
    let c = &data.campaign;
    let mut out = format!("# Campaign `{}`\n\n", c.name);
    if !c.description.is_empty() {
        out.push_str(&format!("{}\n\n", escape(&c.description)));
    }
    let speeds: Vec<String> = c.velocities.iter().map(|v| short(v * 1e3, 6)).collect();
    let seeds: Vec<String> = c.seeds.iter().map(|s| s.to_string()).collect();
    let numerics: Vec<String> = c
        .numerics
        .iter()
        .map(|n| format!("{} contact law, dt = {} s", escape(&n.law), exact(n.dt)))
        .collect();
    let states: Vec<String> = data
        .states
        .iter()
        .map(|s| format!("{} {}", s.jobs, s.state))
        .collect();
    let total: i64 = data.states.iter().map(|s| s.jobs).sum();
    out.push_str(&format!("- database: `{}`\n", c.db_name));
    out.push_str(&format!(
        "- scene: {}, {} grains, travel {} mm\n",
        escape(&c.scene),
        c.grains,
        short(c.travel * 1e3, 6)
    ));
    out.push_str(&format!(
        "- V0: {} mm/s; seeds: {}\n",
        speeds.join(", "),
        seeds.join(", ")
    ));
    out.push_str(&format!("- numerics: {}\n", numerics.join("; ")));
    out.push_str(&format!("- jobs: {total} ({})\n", states.join(", ")));
    if !c.other_campaigns.is_empty() {
        out.push_str(&format!(
            "- the database also holds: {}\n",
            escape(&c.other_campaigns.join(", "))
        ));
    }
    let progress = tables::progress_lines(data);
    if !progress.is_empty() {
        out.push('\n');
        for line in progress.lines() {
            out.push_str(&format!("**Note:** {}\n\n", escape(line)));
        }
    } else {
        out.push('\n');
    }

    let fv = tables::force_velocity(data);
    out.push_str(&format!("## {}\n\n", escape(&fv.title)));
    out.push_str(&table(&fv));
    out.push_str(&figure(plots, "force_velocity.svg"));

    if !data.effects.is_empty() {
        out.push_str("\n## Sensitivity map (one at a time)\n\n");
        out.push_str(&heat_map(data));
        out.push_str(&figure(plots, "sensitivity.svg"));
        let t = tables::tornado(data);
        out.push_str(&format!("\n### {}\n\n", escape(&t.title)));
        out.push_str(&table(&t));
        out.push_str(&figure(plots, "tornado.svg"));
        let s = tables::sensitivity(data);
        out.push_str("\n### Every effect\n\n");
        out.push_str(&table(&s));
    }

    if !data.grid.is_empty() {
        out.push_str(&format!(
            "\n## Grid sweep over {}\n\n",
            escape(&data.grid_axes.join(" × "))
        ));
        out.push_str(&grid_maps(data));
        for p in plots.iter().filter(|p| p.file.starts_with("grid_")) {
            out.push_str(&figure(plots, &p.file));
        }
    }

    if !data.variants.is_empty() {
        let t = tables::variants(data);
        out.push_str(&format!("\n## {}\n\n", escape(&t.title)));
        out.push_str(&table(&t));
        out.push_str(&figure(plots, "variants.svg"));
    }

    if data.accuracy.is_some() {
        let t = tables::accuracy(data);
        out.push_str(&format!("\n## {}\n\n", escape(&t.title)));
        out.push_str(&figure(plots, "accuracy.svg"));
        out.push_str(&table(&t));
    }

    if !data.stability.is_empty() {
        let t = tables::stability(data);
        out.push_str(&format!("\n## {}\n\n", escape(&t.title)));
        out.push_str(&figure(plots, "stability.svg"));
        out.push_str(&table(&t));
    }

    if !data.series.is_empty() && (data.series_asked || !plots.is_empty()) {
        out.push_str("\n## Time series\n\n");
        out.push_str(
            "F: drag from the grains; Z, ρ, N (non-rattlers): whole cell; the shaded band is the ROI passage.\n",
        );
        for s in &data.series {
            let name = tables::series_name(s);
            out.push_str(&format!("\n### {}\n", escape(&tables::series_title(s))));
            if s.samples.is_empty() {
                out.push_str("\n(no samples stored)\n");
                continue;
            }
            let fig = figure(plots, &format!("{name}.svg"));
            if fig.is_empty() || data.series_asked {
                let t = tables::series(s);
                let keep = layout::series_rows(t.rows.len(), 25);
                out.push('\n');
                out.push_str(&table_rows(&t, &keep));
                if keep.len() < t.rows.len() {
                    out.push_str(&format!(
                        "\n({} of {} samples shown)\n",
                        keep.len(),
                        t.rows.len()
                    ));
                }
            }
            out.push_str(&fig);
        }
    }

    if !data.missing.is_empty() {
        let t = tables::missing(data);
        out.push_str(&format!("\n## {}\n\n", escape(&t.title)));
        out.push_str(&table(&t));
    }
    if !data.failures.is_empty() {
        let t = tables::failures(data);
        out.push_str(&format!("\n## {}\n\n", escape(&t.title)));
        out.push_str(&table(&t));
    }
    if !files.is_empty() {
        out.push_str("\n## Files\n\nEvery table as CSV (units in the headers) and JSON: ");
        let links: Vec<String> = files
            .iter()
            .map(|f| format!("[{}.csv]({f}.csv) / [json]({f}.json)", escape(f)))
            .collect();
        out.push_str(&links.join(", "));
        out.push_str("; everything in one file: [report.json](report.json).\n");
    }
    out
}
