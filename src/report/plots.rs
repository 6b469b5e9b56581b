//! SVG plots with plotters: ⟨F⟩ and the pull against V0 with error bars,
//! the sensitivity heat map, the tornado chart, the grid maps and the time
//! series F(t), ρ(t), Z(t), N(t) with the ROI passage shaded.

use super::data::{MeanSem, Numerics, ReportData, Series, SeriesAxis, VariantRow, Verdict};
use super::error::PlotError;
use super::layout::{self, HeatMap};
use super::tables::{self, exact, short};
use crate::engine::contact_law::ContactLaw;
use crate::stability_map::MapPoint;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A plot ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// File name, e.g. 'force_velocity.svg'.
    pub file: String,
    /// What it shows (the Markdown's alt text).
    pub title: String,
    /// The SVG document.
    pub svg: String,
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

const FONT: &str = "sans-serif";
const GREY: RGBColor = RGBColor(120, 120, 120);
const LIGHT: RGBColor = RGBColor(225, 225, 225);
/// Colours of the series, in order.
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(230, 120, 20),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draw on a white SVG canvas of `size` pixels.
fn svg(
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    Ok(buf)
}

fn text_style(size: u32, h: HPos, v: VPos) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).pos(Pos::new(h, v))
}

/// The unit that prints a force of magnitude `max` [N] with small numbers.
fn force_unit(max: f64) -> (f64, &'static str) {
    if max >= 1.0 {
        (1.0, "N")
    } else if max >= 1e-3 {
        (1e3, "mN")
    } else {
        (1e6, "µN")
    }
}

/// A range that holds `values` with a margin; never empty.
fn span(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08)
        .max(hi.abs().max(lo.abs()) * 0.02)
        .max(1e-12);
    (lo - pad, hi + pad)
}

/// Blue for negative, white at 0, red for positive; `t` in [-1, 1].
fn diverging(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let (end, s) = if t < 0.0 {
        ((33.0, 102.0, 172.0), -t)
    } else {
        ((178.0, 24.0, 43.0), t)
    };
    let mix = |a: f64| (255.0 + (a - 255.0) * s).round() as u8;
    RGBColor(mix(end.0), mix(end.1), mix(end.2))
}

/// White at 0 to dark blue at 1.
fn sequential(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(mix(247.0, 8.0), mix(251.0, 48.0), mix(255.0, 107.0))
}

/// Black or white text, whichever reads on `c`.
fn ink(c: RGBColor) -> RGBColor {
    let luminance = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
    if luminance < 140.0 {
        WHITE
    } else {
        BLACK
    }
}

fn numerics_label(n: &Numerics) -> String {
    format!("{}, dt = {} s", n.law, exact(n.dt))
}

/// A vertical error bar from `lo` to `hi` at `x`, with caps of half width `cap`.
fn error_bar(x: f64, lo: f64, hi: f64, cap: f64, color: RGBColor) -> Vec<PathElement<(f64, f64)>> {
    let style = color.stroke_width(2);
    vec![
        PathElement::new(vec![(x, lo), (x, hi)], style),
        PathElement::new(vec![(x - cap, lo), (x + cap, lo)], style),
        PathElement::new(vec![(x - cap, hi), (x + cap, hi)], style),
    ]
}

/// The V0 axis of the force–velocity plot: linear from 0, or logarithmic
/// when the speeds span a decade or more (0.1 mm/s would crowd against 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedAxis {
    /// x = V0 [mm/s].
    Linear,
    /// x = log10(V0 / (1 mm/s)).
    Log,
}

impl SpeedAxis {
    /// The axis for these speeds [mm/s].
    pub fn for_speeds(speeds: &[f64]) -> SpeedAxis {
        let (lo, hi) = speeds
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(l, h), &v| (l.min(v), h.max(v)));
        if lo > 0.0 && hi >= 10.0 * lo {
            SpeedAxis::Log
        } else {
            SpeedAxis::Linear
        }
    }

    /// The axis coordinate of speed `v` [mm/s].
    pub fn at(self, v: f64) -> f64 {
        match self {
            SpeedAxis::Linear => v,
            SpeedAxis::Log => v.log10(),
        }
    }

    /// The speed [mm/s] at axis coordinate `x`.
    pub fn speed(self, x: f64) -> f64 {
        match self {
            SpeedAxis::Linear => x,
            SpeedAxis::Log => 10f64.powf(x),
        }
    }

    /// The axis range that holds `speeds` [mm/s] (from 0 when linear).
    pub fn range(self, speeds: &[f64]) -> (f64, f64) {
        match self {
            SpeedAxis::Linear => {
                let vmax = speeds.iter().fold(0.0_f64, |m, &v| m.max(v));
                let (_, hi) = span(speeds.iter().copied().chain([0.0]));
                (0.0, hi.max(vmax * 1.05))
            }
            SpeedAxis::Log => span(speeds.iter().map(|&v| v.log10())),
        }
    }

    /// The speeds [mm/s] at which a log axis from `xlo` to `xhi` (axis
    /// units) is labelled: 1, 2 and 5 × 10^k; None for a linear axis, which
    /// the chart labels itself.
    pub fn ticks(self, xlo: f64, xhi: f64) -> Option<Vec<f64>> {
        if self == SpeedAxis::Linear {
            return None;
        }
        let mut out = Vec::new();
        for k in (xlo.floor() as i32)..=(xhi.ceil() as i32) {
            for m in [1.0, 2.0, 5.0] {
                let v = m * 10f64.powi(k);
                let x = v.log10();
                if x >= xlo && x <= xhi {
                    out.push(v);
                }
            }
        }
        Some(out)
    }

    /// The axis title.
    pub fn description(self) -> &'static str {
        match self {
            SpeedAxis::Linear => "intruder speed V0 [mm/s]",
            SpeedAxis::Log => "intruder speed V0 [mm/s] (log scale)",
        }
    }
}

/// ⟨F⟩ and the pull against V0, ± standard error over seeds.
pub fn force_velocity(data: &ReportData) -> Result<Option<Plot>, PlotError> {
    let rows: Vec<_> = data
        .force_velocity
        .iter()
        .filter_map(|r| r.stats.as_ref().map(|s| (r, s)))
        .collect();
    if rows.is_empty() {
        return Ok(None);
    }
    let mut groups: Vec<Numerics> = Vec::new();
    for (r, _) in &rows {
        if !groups.contains(&r.numerics) {
            groups.push(r.numerics.clone());
        }
    }
    let bounds = |m: f64, e: Option<f64>| [m - e.unwrap_or(0.0), m + e.unwrap_or(0.0)];
    let all: Vec<f64> = rows
        .iter()
        .flat_map(|(_, s)| {
            let mut v = bounds(s.drag_mean, s.drag_sem).to_vec();
            if let Some(p) = s.pull_mean {
                v.extend(bounds(p, s.pull_sem));
            }
            v
        })
        .collect();
    let (scale, unit) = force_unit(all.iter().fold(0.0, |m, v| m.max(v.abs())));
    let (lo, hi) = span(all.iter().map(|v| v * scale).chain([0.0]));
    let speeds: Vec<f64> = rows.iter().map(|(r, _)| r.v0_mm_s).collect();
    let axis = SpeedAxis::for_speeds(&speeds);
    let (xlo, xhi) = axis.range(&speeds);
    // Half width of an error bar's caps, in axis units.
    let cap = 0.012 * (xhi - xlo);
    // Drag and pull are drawn this far left and right of their V0, so that
    // their error bars do not overlap.
    let apart = 0.8 * cap;
    let seeds_text = {
        let mut s: Vec<i64> = rows.iter().map(|(_, s)| s.seeds).collect();
        s.sort();
        s.dedup();
        s.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" or ")
    };
    let title = format!(
        "Force–velocity: <F> and pull against V0, campaign {}",
        data.campaign.name
    );
    let svg = svg((900, 600), |root| {
        let (main, foot) = root.split_vertically(565);
        let mut chart = ChartBuilder::on(&main)
            .caption(&title, (FONT, 24))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d(xlo..xhi, lo..hi)?;
        let ticks = axis.ticks(xlo, xhi);
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(axis.description())
            .y_desc(format!("force [{unit}]"))
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 19))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_label_formatter(&|v| short(*v, 4))
            .y_label_formatter(&|v| short(*v, 4));
        if ticks.is_some() {
            // A log axis gets its ticks at 1, 2, 5 × 10^k mm/s, drawn below.
            mesh.disable_x_mesh().x_labels(0);
        }
        mesh.draw()?;
        for v in ticks.unwrap_or_default() {
            let x = axis.at(v);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, lo), (x, hi)],
                LIGHT.stroke_width(1),
            )))?;
            let (px, py) = chart.backend_coord(&(x, lo));
            main.draw_text(
                &short(v, 4),
                &text_style(17, HPos::Center, VPos::Top),
                (px, py + 8),
            )?;
        }
        for (g, numerics) in groups.iter().enumerate() {
            let suffix = if groups.len() > 1 {
                format!(" ({})", numerics_label(numerics))
            } else {
                String::new()
            };
            let mine: Vec<_> = rows
                .iter()
                .filter(|(r, _)| r.numerics == *numerics)
                .collect();
            let drag_color = PALETTE[(2 * g) % PALETTE.len()];
            let pull_color = PALETTE[(2 * g + 1) % PALETTE.len()];
            let drag: Vec<(f64, f64)> = mine
                .iter()
                .map(|(r, s)| (axis.at(r.v0_mm_s) - apart, s.drag_mean * scale))
                .collect();
            chart
                .draw_series(LineSeries::new(drag.clone(), drag_color.stroke_width(2)))?
                .label(format!("drag <F> from the grains{suffix}"))
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (24, 0)], drag_color.stroke_width(2))
                        + Circle::new((12, 0), 5, drag_color.filled())
                });
            chart.draw_series(drag.iter().map(|&p| Circle::new(p, 5, drag_color.filled())))?;
            for (r, s) in &mine {
                if let Some(e) = s.drag_sem {
                    let (lo, hi) = ((s.drag_mean - e) * scale, (s.drag_mean + e) * scale);
                    let x = axis.at(r.v0_mm_s) - apart;
                    chart.draw_series(error_bar(x, lo, hi, cap, drag_color))?;
                }
            }
            let pull: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|(r, s)| s.pull_mean.map(|p| (axis.at(r.v0_mm_s) + apart, p * scale)))
                .collect();
            chart
                .draw_series(DashedLineSeries::new(
                    pull.clone(),
                    8,
                    5,
                    pull_color.stroke_width(2),
                ))?
                .label(format!("pull = drag + intruder plate friction{suffix}"))
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (24, 0)], pull_color.stroke_width(2))
                        + TriangleMarker::new((12, 0), 6, pull_color.filled())
                });
            chart.draw_series(
                pull.iter()
                    .map(|&p| TriangleMarker::new(p, 6, pull_color.filled())),
            )?;
            for (r, s) in &mine {
                if let (Some(p), Some(e)) = (s.pull_mean, s.pull_sem) {
                    let (lo, hi) = ((p - e) * scale, (p + e) * scale);
                    let x = axis.at(r.v0_mm_s) + apart;
                    chart.draw_series(error_bar(x, lo, hi, cap, pull_color))?;
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.9))
            .border_style(GREY)
            .draw()?;
        let bars = if seeds_text == "1" {
            "no error bars: one seed per point".to_string()
        } else {
            format!("error bars: ± standard error over {seeds_text} seeds (none where one seed)")
        };
        foot.draw_text(
            &format!("mean drag in the ROI; {bars}; drag and pull drawn slightly apart in V0"),
            &text_style(15, HPos::Left, VPos::Center).color(&GREY),
            (110, 15),
        )?;
        Ok(())
    })?;
    Ok(Some(Plot {
        file: "force_velocity.svg".into(),
        title,
        svg,
    }))
}

/// Width in pixels of `s` at font size `size`, roughly (for layout).
fn text_width(s: &str, size: u32) -> i32 {
    (s.chars().count() as f64 * size as f64 * 0.56).ceil() as i32
}

/// A labelled grid of coloured cells: `cells[row][col]` = (fill, text, dim).
struct CellMap<'a> {
    title: &'a str,
    x_desc: &'a str,
    col_labels: Vec<String>,
    row_labels: Vec<String>,
    cells: Vec<Vec<Option<(RGBColor, String, bool)>>>,
    /// A first row of plain text (e.g. the base ⟨F⟩), not coloured.
    header_row: Option<(String, Vec<String>)>,
    /// The colour bar: (colour at t, label at t) for t from 0 to 1.
    bar: Vec<(RGBColor, Option<String>)>,
    bar_desc: String,
    foot: Vec<String>,
}

fn cell_map(m: &CellMap) -> Result<String, PlotError> {
    let cell_w = m
        .col_labels
        .iter()
        .map(|l| text_width(l, 15) + 24)
        .chain([118])
        .max()
        .unwrap_or(118);
    let cell_h = 34;
    let label_w = m
        .row_labels
        .iter()
        .chain(m.header_row.iter().map(|(l, _)| l))
        .map(|l| text_width(l, 15))
        .max()
        .unwrap_or(80)
        + 24;
    let left = label_w + 10;
    let top = 100;
    let extra = i32::from(m.header_row.is_some());
    let rows = m.row_labels.len() as i32 + extra;
    let cols = m.col_labels.len() as i32;
    let bar_x = left + cols * cell_w + 40;
    let bar_h = (rows * cell_h).max(160);
    let foot_top = top + bar_h + 30;
    let width = (bar_x + 110).max(text_width(m.title, 22) + 40).max(
        m.foot
            .iter()
            .map(|l| text_width(l, 14) + 24)
            .max()
            .unwrap_or(0),
    );
    let height = foot_top + 22 * m.foot.len() as i32 + 6;
    svg((width as u32, height as u32), |root| {
        root.draw_text(
            m.title,
            &text_style(22, HPos::Center, VPos::Center),
            (width / 2, 24),
        )?;
        root.draw_text(
            m.x_desc,
            &text_style(17, HPos::Center, VPos::Center),
            (left + cols * cell_w / 2, 56),
        )?;
        for (i, l) in m.col_labels.iter().enumerate() {
            root.draw_text(
                l,
                &text_style(16, HPos::Center, VPos::Center),
                (left + i as i32 * cell_w + cell_w / 2, top - 16),
            )?;
        }
        let mut y = top;
        if let Some((label, values)) = &m.header_row {
            root.draw_text(
                label,
                &text_style(15, HPos::Right, VPos::Center).color(&GREY),
                (left - 10, y + cell_h / 2),
            )?;
            for (i, v) in values.iter().enumerate() {
                root.draw_text(
                    v,
                    &text_style(15, HPos::Center, VPos::Center).color(&GREY),
                    (left + i as i32 * cell_w + cell_w / 2, y + cell_h / 2),
                )?;
            }
            y += cell_h;
        }
        for (j, label) in m.row_labels.iter().enumerate() {
            let y0 = y + j as i32 * cell_h;
            root.draw_text(
                label,
                &text_style(15, HPos::Right, VPos::Center),
                (left - 10, y0 + cell_h / 2),
            )?;
            for i in 0..cols {
                let x0 = left + i * cell_w;
                let rect = [(x0, y0), (x0 + cell_w, y0 + cell_h)];
                match &m.cells[j][i as usize] {
                    Some((fill, text, dim)) => {
                        root.draw(&Rectangle::new(rect, fill.filled()))?;
                        let color = if *dim { GREY } else { ink(*fill) };
                        let style = if *dim {
                            TextStyle::from((FONT, 15).into_font().style(FontStyle::Italic))
                                .pos(Pos::new(HPos::Center, VPos::Center))
                        } else {
                            text_style(15, HPos::Center, VPos::Center)
                        };
                        root.draw_text(
                            text,
                            &style.color(&color),
                            (x0 + cell_w / 2, y0 + cell_h / 2),
                        )?;
                    }
                    None => {
                        root.draw_text(
                            "—",
                            &text_style(15, HPos::Center, VPos::Center).color(&GREY),
                            (x0 + cell_w / 2, y0 + cell_h / 2),
                        )?;
                    }
                }
                root.draw(&Rectangle::new(rect, WHITE.stroke_width(2)))?;
            }
        }
        // The colour bar, top = the last entry.
        let bar_top = top;
        let n = m.bar.len().max(1) as i32;
        for (k, (c, label)) in m.bar.iter().enumerate() {
            let k = k as i32;
            let y1 = bar_top + bar_h - k * bar_h / n;
            let y0 = bar_top + bar_h - (k + 1) * bar_h / n;
            root.draw(&Rectangle::new([(bar_x, y0), (bar_x + 18, y1)], c.filled()))?;
            if let Some(l) = label {
                root.draw_text(
                    l,
                    &text_style(14, HPos::Left, VPos::Center),
                    (bar_x + 24, (y0 + y1) / 2),
                )?;
            }
        }
        root.draw(&Rectangle::new(
            [(bar_x, bar_top), (bar_x + 18, bar_top + bar_h)],
            GREY.stroke_width(1),
        ))?;
        root.draw_text(
            &m.bar_desc,
            &text_style(15, HPos::Center, VPos::Center),
            (bar_x + 9, bar_top - 16),
        )?;
        for (k, line) in m.foot.iter().enumerate() {
            root.draw_text(
                line,
                &text_style(14, HPos::Left, VPos::Center).color(&GREY),
                (12, foot_top + 22 * k as i32),
            )?;
        }
        Ok(())
    })
}

/// A colour bar of `steps` entries from `lo` to `hi`, labelled at the ends and the middle.
fn colour_bar(
    steps: usize,
    lo: f64,
    hi: f64,
    color: impl Fn(f64) -> RGBColor,
    label: impl Fn(f64) -> String,
) -> Vec<(RGBColor, Option<String>)> {
    (0..steps)
        .map(|k| {
            let t = k as f64 / (steps - 1) as f64;
            let v = lo + (hi - lo) * t;
            let labelled = k == 0 || k == steps - 1 || 2 * k == steps - 1;
            (color(t), labelled.then(|| label(v)))
        })
        .collect()
}

/// The sensitivity heat map: ΔF/F per coefficient level (rows) and V0 (columns).
pub fn sensitivity(data: &ReportData) -> Result<Option<Plot>, PlotError> {
    let effects = &data.effects;
    if effects.is_empty() {
        return Ok(None);
    }
    let map = HeatMap::of(data);
    let vmax = effects
        .iter()
        .map(|e| e.relative_change.abs())
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-6);
    let (scale, unit) = force_unit(
        effects
            .iter()
            .map(|e| e.base_drag_mean.abs())
            .fold(0.0, f64::max),
    );
    let cells = map
        .rows
        .iter()
        .map(|r| {
            map.columns
                .iter()
                .map(|c| {
                    map.cell(r, c).map(|e| {
                        let pct = format!("{:+.1} %", e.relative_change * 100.0);
                        let (text, dim) = match e.verdict {
                            Verdict::Effect => (pct, false),
                            Verdict::WithinNoise => (format!("≈ {pct}"), true),
                            Verdict::NoiseUnknown => (format!("{pct} ?"), false),
                        };
                        let mut fill = diverging(e.relative_change / vmax);
                        if dim {
                            let m = |a: u8| ((a as u16 + 2 * 240) / 3) as u8;
                            fill = RGBColor(m(fill.0), m(fill.1), m(fill.2));
                        }
                        (fill, text, dim)
                    })
                })
                .collect()
        })
        .collect();
    let base_values = map
        .columns
        .iter()
        .map(|c| {
            c.base
                .map(|e| short(e.base_drag_mean * scale, 4))
                .unwrap_or_else(|| "—".into())
        })
        .collect();
    let title = format!(
        "Sensitivity map: change of <F> from the base run, campaign {}",
        data.campaign.name
    );
    let svg = cell_map(&CellMap {
        title: &title,
        x_desc: "intruder speed V0 [mm/s]",
        col_labels: map.columns.iter().map(|c| c.label.clone()).collect(),
        row_labels: map.rows.iter().map(|r| r.label.clone()).collect(),
        cells,
        header_row: Some((format!("base <F> [{unit}]"), base_values)),
        bar: colour_bar(21, -vmax * 100.0, vmax * 100.0, |t| diverging(2.0 * t - 1.0), |v| {
            format!("{v:+.1}")
        }),
        bar_desc: "ΔF/F [%]".into(),
        foot: vec![
            "ΔF/F = <F>_level / <F>_base − 1 [%]; ≈ (pale, italic): within noise, ? : noise unknown (one seed)".into(),
            tables::noise_rule(),
        ],
    })?;
    Ok(Some(Plot {
        file: "sensitivity.svg".into(),
        title,
        svg,
    }))
}

/// The tornado chart: the coefficients by the size of their effect.
pub fn tornado(data: &ReportData) -> Result<Option<Plot>, PlotError> {
    let rows = &data.tornado;
    if rows.is_empty() {
        return Ok(None);
    }
    let n = rows.len();
    let (lo, hi) = span(
        rows.iter()
            .flat_map(|r| [r.lowest * 100.0, r.highest * 100.0])
            .chain([0.0]),
    );
    let label_w = rows
        .iter()
        .map(|r| text_width(&r.coefficient, 16))
        .max()
        .unwrap_or(60)
        + 30;
    let title = format!(
        "Tornado: coefficients ranked by their effect on <F>, campaign {}",
        data.campaign.name
    );
    let height = 150 + 46 * n as u32;
    let svg = svg((900, height), |root| {
        let (main, foot) = root.split_vertically(height as i32 - 34);
        let mut chart = ChartBuilder::on(&main)
            .caption(&title, (FONT, 22))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(label_w as u32)
            .build_cartesian_2d(lo..hi, -0.5..(n as f64 - 0.5))?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(0)
            .x_desc("change of <F> from the base run, ΔF/F [%]")
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_label_formatter(&|v| short(*v, 4))
            .draw()?;
        let y_of = |rank: usize| (n - rank) as f64;
        for r in rows {
            let y = y_of(r.rank);
            if r.lowest < 0.0 {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(r.lowest * 100.0, y - 0.32), (0.0, y + 0.32)],
                    diverging(-0.75).filled(),
                )))?;
            }
            if r.highest > 0.0 {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(0.0, y - 0.32), (r.highest * 100.0, y + 0.32)],
                    diverging(0.75).filled(),
                )))?;
            }
            let (px, py) = chart.backend_coord(&(lo, y));
            root.draw_text(
                &r.coefficient,
                &text_style(16, HPos::Right, VPos::Center),
                (px - 10, py),
            )?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
            BLACK.stroke_width(1),
        )))?;
        for e in &data.effects {
            let Some(r) = rows.iter().find(|r| r.coefficient == e.coefficient) else {
                continue;
            };
            let p = (e.relative_change * 100.0, y_of(r.rank));
            match e.verdict {
                Verdict::Effect => {
                    chart.draw_series(std::iter::once(Circle::new(p, 5, BLACK.filled())))?
                }
                Verdict::WithinNoise => {
                    chart.draw_series(std::iter::once(Circle::new(p, 5, BLACK.stroke_width(1))))?
                }
                Verdict::NoiseUnknown => {
                    chart.draw_series(std::iter::once(Circle::new(p, 5, GREY.filled())))?
                }
            };
        }
        foot.draw_text(
            "bars: lowest and highest ΔF/F over levels and velocities; dots: each level at each V0 \
             (hollow: within noise, grey: noise unknown)",
            &text_style(14, HPos::Left, VPos::Center).color(&GREY),
            (12, 14),
        )?;
        Ok(())
    })?;
    Ok(Some(Plot {
        file: "tornado.svg".into(),
        title,
        svg,
    }))
}

/// The grid maps of ⟨F⟩, one per numerics and V0 (two grid axes only).
pub fn grid(data: &ReportData) -> Result<Vec<Plot>, PlotError> {
    let Some(maps) = layout::grid_maps(data) else {
        return Ok(Vec::new());
    };
    let several = maps.len() > 1;
    let mut out = Vec::new();
    for (k, map) in maps.iter().enumerate() {
        let (row_axis, col_axis, n) = (map.row_axis, map.col_axis, &map.numerics);
        let (fmin, fmax) = map
            .cells
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), g| {
                (a.min(g.stats.drag_mean), b.max(g.stats.drag_mean))
            });
        let (scale, unit) = force_unit(fmax.abs().max(fmin.abs()));
        let t_of = |f: f64| {
            if fmax > fmin {
                (f - fmin) / (fmax - fmin)
            } else {
                0.5
            }
        };
        // Rows top to bottom from the largest value, like a y axis.
        let rows: Vec<f64> = map.row_values.iter().rev().copied().collect();
        let cols = &map.col_values;
        let grid_cells = rows
            .iter()
            .map(|r| {
                cols.iter()
                    .map(|c| {
                        map.cell(*r, *c).map(|g| {
                            let fill = sequential(0.1 + 0.85 * t_of(g.stats.drag_mean));
                            (fill, short(g.stats.drag_mean * scale, 4), false)
                        })
                    })
                    .collect()
            })
            .collect();
        let title = format!(
            "<F> [{unit}] over {row_axis} × {col_axis} at V0 = {} mm/s{}",
            short(map.v0_mm_s, 6),
            if several {
                format!(" ({})", numerics_label(n))
            } else {
                String::new()
            }
        );
        let svg = cell_map(&CellMap {
            title: &title,
            x_desc: &format!("{col_axis} [{}]", super::data::coefficient_unit(col_axis)),
            col_labels: cols.iter().map(|c| exact(*c)).collect(),
            row_labels: rows
                .iter()
                .map(|r| format!("{row_axis} = {}", exact(*r)))
                .collect(),
            cells: grid_cells,
            header_row: None,
            bar: colour_bar(
                21,
                fmin * scale,
                fmax * scale,
                |t| sequential(0.1 + 0.85 * t),
                |v| short(v, 4),
            ),
            bar_desc: format!("<F> [{unit}]"),
            foot: vec![format!(
                "mean drag in the ROI over the seeds; {} contact law, dt = {} s",
                n.law,
                exact(n.dt)
            )],
        })?;
        out.push(Plot {
            file: format!("grid_{}.svg", k + 1),
            title,
            svg,
        });
    }
    Ok(out)
}

/// F, ρ, Z, N of one job against time or the intruder's position, the ROI
/// passage shaded.
pub fn series(s: &Series, axis: SeriesAxis) -> Result<Option<Plot>, PlotError> {
    if s.samples.is_empty() {
        return Ok(None);
    }
    // The abscissa of a sample: time [s] or intruder position [mm].
    let abscissa = |p: &super::data::SeriesSample| match axis {
        SeriesAxis::Time => p.time,
        SeriesAxis::Position => p.intruder_x * 1000.0,
    };
    let t0 = s.samples.first().map(abscissa).unwrap_or(0.0);
    let t1 = s.samples.last().map(abscissa).unwrap_or(1.0);
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let (scale, unit) = force_unit(s.samples.iter().fold(0.0, |m, p| m.max(p.drag.abs())));
    let force_desc = format!("drag F [{unit}]");
    type Pick = fn(&super::data::SeriesSample) -> f64;
    let panels: [(&str, Pick, f64); 4] = [
        (&force_desc, |p| p.drag, scale),
        ("anisotropy ρ [-]", |p| p.rho, 1.0),
        ("contact number Z [-]", |p| p.z, 1.0),
        ("non-rattlers N [-]", |p| p.nonrattlers as f64, 1.0),
    ];
    let roi = match axis {
        SeriesAxis::Time => s.roi_passage(),
        SeriesAxis::Position => s
            .roi_half_width
            .map(|h| ((-h * 1000.0).max(t0), (h * 1000.0).min(t1)))
            .filter(|(a, b)| a < b),
    };
    let x_first = s.samples[0].intruder_x * 1000.0;
    let x_last = s.samples[s.samples.len() - 1].intruder_x * 1000.0;
    let title = tables::series_title(s);
    let svg = svg((900, 980), |root| {
        let (head, body) = root.split_vertically(70);
        head.draw_text(
            &title,
            &text_style(21, HPos::Center, VPos::Center),
            (450, 22),
        )?;
        let mut sub = format!(
            "intruder x from {} to {} mm; {} contact law, dt = {} s",
            short(x_first, 4),
            short(x_last, 4),
            s.numerics.law,
            exact(s.numerics.dt)
        );
        if let Some(h) = s.roi_half_width {
            sub.push_str(&format!(
                "; shaded: ROI passage, |x| ≤ {} mm",
                short(h * 1000.0, 4)
            ));
        }
        head.draw_text(
            &sub,
            &text_style(15, HPos::Center, VPos::Center).color(&GREY),
            (450, 50),
        )?;
        let areas = body.split_evenly((4, 1));
        for (k, (area, (desc, pick, factor))) in areas.iter().zip(panels.iter()).enumerate() {
            let last = k + 1 == panels.len();
            let values: Vec<(f64, f64)> = s
                .samples
                .iter()
                .map(|p| (abscissa(p), pick(p) * factor))
                .collect();
            let (lo, hi) = span(values.iter().map(|v| v.1));
            let mut chart = ChartBuilder::on(area)
                .margin_left(12)
                .margin_right(24)
                .margin_top(8)
                .margin_bottom(4)
                .x_label_area_size(if last { 50 } else { 22 })
                .y_label_area_size(95)
                .build_cartesian_2d(t0..t1, lo..hi)?;
            if let Some((a, b)) = roi {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b, hi)],
                    RGBColor(255, 226, 160).mix(0.55).filled(),
                )))?;
            }
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(*desc)
                .y_labels(5)
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 16))
                .light_line_style(TRANSPARENT)
                .bold_line_style(LIGHT)
                .x_label_formatter(&|v| short(*v, 4))
                .y_label_formatter(&|v| short(*v, 4));
            if last {
                mesh.x_desc(match axis {
                    SeriesAxis::Time => "time t [s]",
                    SeriesAxis::Position => "intruder position x [mm]",
                });
            }
            mesh.draw()?;
            chart.draw_series(LineSeries::new(
                values,
                PALETTE[k % PALETTE.len()].stroke_width(2),
            ))?;
            if k == 0 {
                if let Some((a, b)) = roi {
                    let (px, py) = chart.backend_coord(&(0.5 * (a + b), hi));
                    root.draw_text(
                        "ROI",
                        &text_style(15, HPos::Center, VPos::Top).color(&GREY),
                        (px, py + 4),
                    )?;
                }
            }
        }
        Ok(())
    })?;
    Ok(Some(Plot {
        file: format!("{}.svg", tables::series_name(s)),
        title,
        svg,
    }))
}

/// Short name of a variant for an axis: 'default', 'static_friction: reset'.
fn variant_tick(v: &VariantRow) -> String {
    if v.option.is_empty() {
        v.choice.clone()
    } else {
        format!("{}: {}", v.option, v.choice)
    }
}

/// ⟨F⟩, pull, std(F), ⟨Z⟩, ⟨ρ⟩ and N of each model variant, one panel per
/// figure, one colour per V0 (and numerics), ± standard error over seeds.
pub fn variants(data: &ReportData) -> Result<Option<Plot>, PlotError> {
    let rows = &data.variants;
    if rows.is_empty() {
        return Ok(None);
    }
    let mut ticks: Vec<String> = Vec::new();
    let mut groups: Vec<(Numerics, f64, f64)> = Vec::new();
    for v in rows {
        let t = variant_tick(v);
        if !ticks.contains(&t) {
            ticks.push(t);
        }
        if !groups
            .iter()
            .any(|(n, v0, _)| *n == v.numerics && *v0 == v.v0)
        {
            groups.push((v.numerics.clone(), v.v0, v.v0_mm_s));
        }
    }
    let several = data.campaign.numerics.len() > 1;
    type Pick = fn(&VariantRow) -> &MeanSem;
    let panels: [(&str, bool, Pick); 6] = [
        ("<F> drag from the grains", true, |v| &v.drag),
        ("pull", true, |v| &v.pull),
        ("std(F) in time", true, |v| &v.drag_std),
        ("<Z> contact number", false, |v| &v.z),
        ("<ρ> anisotropy", false, |v| &v.rho),
        ("N non-rattlers", false, |v| &v.nonrattlers),
    ];
    let forces: Vec<f64> = rows
        .iter()
        .flat_map(|v| [&v.drag, &v.pull, &v.drag_std])
        .filter_map(|m| m.mean.map(|x| x.abs() + m.sem.unwrap_or(0.0)))
        .collect();
    let (scale, unit) = force_unit(forces.iter().fold(0.0, |m, v| m.max(*v)));
    let title = format!(
        "Model variants against the default model, campaign {}",
        data.campaign.name
    );
    let n = ticks.len() as f64;
    let svg = svg((1260, 860), |root| {
        let (head, rest) = root.split_vertically(50);
        let (body, foot) = rest.split_vertically(770);
        head.draw_text(
            &title,
            &text_style(24, HPos::Center, VPos::Center),
            (630, 28),
        )?;
        let (left, right) = body.split_horizontally(420);
        let (middle, right) = right.split_horizontally(420);
        let mut cells = Vec::new();
        for column in [left, middle, right] {
            let (top, bottom) = column.split_vertically(385);
            cells.push(top);
            cells.push(bottom);
        }
        // Column-major cells: forces in the top row, the network below.
        let order = [0, 2, 4, 1, 3, 5];
        for (k, (name, is_force, pick)) in panels.iter().enumerate() {
            let area = &cells[order[k]];
            let factor = if *is_force { scale } else { 1.0 };
            let values = rows.iter().flat_map(|v| {
                let m = pick(v);
                let e = m.sem.unwrap_or(0.0);
                m.mean
                    .map(|x| [(x - e) * factor, (x + e) * factor])
                    .into_iter()
                    .flatten()
            });
            let (lo, hi) = span(values.chain(if *is_force { Some(0.0) } else { None }));
            let label = if *is_force {
                format!("{name} [{unit}]")
            } else {
                format!("{name} [-]")
            };
            let first_column = order[k] < 2;
            let mut chart = ChartBuilder::on(area)
                .caption(&label, (FONT, 17))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(if first_column { 170 } else { 12 })
                .build_cartesian_2d(lo..hi, -0.5..(n - 0.5))?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(0)
                .label_style((FONT, 13))
                .light_line_style(WHITE)
                .bold_line_style(LIGHT)
                .x_labels(5)
                .x_label_formatter(&|v| short(*v, 4))
                .draw()?;
            // Categories from the top down.
            let y_of = |t: &str| n - 1.0 - ticks.iter().position(|x| x == t).unwrap_or(0) as f64;
            for (i, t) in ticks.iter().enumerate() {
                let y = n - 1.0 - i as f64;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(lo, y), (hi, y)],
                    LIGHT.stroke_width(1),
                )))?;
                if first_column {
                    let (px, py) = chart.as_coord_spec().translate(&(lo, y));
                    root.draw_text(t, &text_style(13, HPos::Right, VPos::Center), (px - 8, py))?;
                }
            }
            let g_count = groups.len() as f64;
            for (g, (numerics, v0, _)) in groups.iter().enumerate() {
                let color = PALETTE[g % PALETTE.len()];
                let offset = 0.18 * (g as f64 - (g_count - 1.0) / 2.0);
                let mine = rows
                    .iter()
                    .filter(|v| v.numerics == *numerics && v.v0 == *v0);
                let mut points = Vec::new();
                for v in mine {
                    let m = pick(v);
                    let Some(x) = m.mean else { continue };
                    let y = y_of(&variant_tick(v)) + offset;
                    points.push((x * factor, y));
                    if let Some(e) = m.sem {
                        let style = color.stroke_width(2);
                        let (a, b) = ((x - e) * factor, (x + e) * factor);
                        chart.draw_series([
                            PathElement::new(vec![(a, y), (b, y)], style),
                            PathElement::new(vec![(a, y - 0.06), (a, y + 0.06)], style),
                            PathElement::new(vec![(b, y - 0.06), (b, y + 0.06)], style),
                        ])?;
                    }
                }
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 5, color.filled())))?;
            }
        }
        foot.draw_text(
            "points: mean over seeds; bars: ± standard error over seeds (none with one seed)",
            &text_style(14, HPos::Left, VPos::Center).color(&GREY),
            (20, 18),
        )?;
        let mut x = 700;
        for (g, (numerics, _, v0_mm_s)) in groups.iter().enumerate() {
            let color = PALETTE[g % PALETTE.len()];
            let legend = if several {
                format!(
                    "V0 = {} mm/s ({})",
                    short(*v0_mm_s, 4),
                    numerics_label(numerics)
                )
            } else {
                format!("V0 = {} mm/s", short(*v0_mm_s, 4))
            };
            foot.draw(&Circle::new((x, 18), 5, color.filled()))?;
            foot.draw_text(
                &legend,
                &text_style(14, HPos::Left, VPos::Center),
                (x + 12, 18),
            )?;
            x += text_width(&legend, 14) + 40;
        }
        Ok(())
    })?;
    Ok(Some(Plot {
        file: "variants.svg".into(),
        title,
        svg,
    }))
}

/// The speed–accuracy chart: each alternative at its cost (particle-steps
/// integrated per mm, log) and its |error of ⟨F⟩| (log), one marker per kind, its seed
/// noise as a bar; the reference's own seed noise (2 SEM) as a band; the
/// Pareto front as steps, down to the reference's cost.
pub fn accuracy(data: &ReportData) -> Result<Option<Plot>, PlotError> {
    use crate::domain::AlternativeKind;
    let Some(study) = &data.accuracy else {
        return Ok(None);
    };
    let points: Vec<(&crate::accuracy::StudyPoint, f64, f64, Option<f64>)> = study
        .points
        .iter()
        .filter_map(|p| {
            let e = p.errors.drag?;
            Some((p, p.cost?.particle_steps_per_mm, e.relative.abs(), e.noise))
        })
        .collect();
    let reference_cost = study.reference.cost.map(|c| c.particle_steps_per_mm);
    if points.is_empty() {
        return Ok(None);
    }
    let band = study.reference.drag_noise().map(|n| 2.0 * n);
    let costs: Vec<f64> = points.iter().map(|p| p.1).chain(reference_cost).collect();
    let (x0, x1) = costs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
    let errors: Vec<f64> = points
        .iter()
        .flat_map(|p| [p.2, p.2 + p.3.unwrap_or(0.0)])
        .chain(band)
        .filter(|e| *e > 0.0)
        .collect();
    let (e0, e1) = errors
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
    let (x0, x1) = (x0 / 1.6, x1 * 1.6);
    // Errors below 1e-4 (0.01 %) are drawn at the floor.
    let floor = (e0 / 3.0).max(1e-4);
    let (y0, y1) = (floor, (e1 * 2.0).max(floor * 10.0));
    let at_floor = |e: f64| e.max(y0);
    let kinds: Vec<AlternativeKind> = AlternativeKind::ALL
        .into_iter()
        .filter(|k| points.iter().any(|p| p.0.kind == *k))
        .collect();
    let title = format!(
        "Speed against accuracy: |error of <F>| against cost, campaign {}",
        data.campaign.name
    );
    let unstable: Vec<String> = study
        .points
        .iter()
        .filter(|p| p.unstable_seeds > 0)
        .map(|p| format!("{} ({} of its seeds)", p.name, p.unstable_seeds))
        .collect();
    let svg = svg((960, 660), |root| {
        let (main, foot) = root.split_vertically(610);
        let mut chart = ChartBuilder::on(&main)
            .caption(&title, (FONT, 22))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("cost [particle-steps integrated per mm of travel]")
            .y_desc("|error of <F>| against the reference")
            .x_labels(14)
            .y_labels(14)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 18))
            .light_line_style(WHITE)
            .bold_line_style(LIGHT)
            .x_label_formatter(&|v| format!("{v:.1e}"))
            .y_label_formatter(&|v| format!("{} %", short(*v * 100.0, 3)))
            .draw()?;
        if let Some(b) = band {
            let top = b.max(y0);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x1, top)],
                    RGBColor(200, 200, 200).mix(0.45).filled(),
                )))?
                .label(format!(
                    "reference's seed noise, 2 SEM = {} %",
                    short(b * 100.0, 3)
                ))
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x, y - 5), (x + 16, y + 5)],
                        RGBColor(200, 200, 200).filled(),
                    )
                });
        }
        if let Some(rc) = reference_cost {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(rc, y0), (rc, y1)],
                    5,
                    4,
                    BLACK.stroke_width(1),
                ))?
                .label("reference cost (its error is 0)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(1))
                });
        }
        // The Pareto front as steps: each front point holds until a cheaper
        // one, the last drops at the reference's cost.
        let mut front: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.0.pareto)
            .map(|p| (p.1, at_floor(p.2)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !front.is_empty() {
            let mut steps = Vec::new();
            for (i, &(c, e)) in front.iter().enumerate() {
                steps.push((c, e));
                let next = front.get(i + 1).map(|p| p.0).or(reference_cost);
                if let Some(nc) = next {
                    if nc > c {
                        steps.push((nc, e));
                    }
                }
            }
            if let (Some(rc), Some(&(_, e))) = (reference_cost, front.last()) {
                if rc > front.last().map_or(rc, |p| p.0) {
                    steps.push((rc, e));
                    steps.push((rc, y0));
                }
            }
            chart
                .draw_series(LineSeries::new(steps, GREY.stroke_width(2)))?
                .label("Pareto front")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], GREY.stroke_width(2)));
        }
        for (k, kind) in kinds.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mine: Vec<_> = points.iter().filter(|p| p.0.kind == *kind).collect();
            for p in &mine {
                if let Some(n) = p.3 {
                    let lo = at_floor(p.2 - n);
                    let hi = at_floor(p.2 + n);
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(p.1, lo), (p.1, hi)],
                        color.stroke_width(1),
                    )))?;
                }
            }
            let label = kind.to_string();
            let at =
                |p: &&&(&crate::accuracy::StudyPoint, f64, f64, Option<f64>)| (p.1, at_floor(p.2));
            let style = color.filled();
            // One marker shape per kind (in the legend too), each its own type.
            match k % 4 {
                0 => {
                    chart
                        .draw_series(mine.iter().map(|p| Circle::new(at(&p), 6, style)))?
                        .label(label)
                        .legend(move |(x, y)| Circle::new((x + 8, y), 5, style));
                }
                1 => {
                    chart
                        .draw_series(mine.iter().map(|p| TriangleMarker::new(at(&p), 7, style)))?
                        .label(label)
                        .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 6, style));
                }
                2 => {
                    chart
                        .draw_series(mine.iter().map(|p| {
                            EmptyElement::at(at(&p)) + Rectangle::new([(-5, -5), (5, 5)], style)
                        }))?
                        .label(label)
                        .legend(move |(x, y)| {
                            EmptyElement::at((x + 8, y)) + Rectangle::new([(-4, -4), (4, 4)], style)
                        });
                }
                _ => {
                    let stroke = color.stroke_width(3);
                    chart
                        .draw_series(mine.iter().map(|p| Cross::new(at(&p), 6, stroke)))?
                        .label(label)
                        .legend(move |(x, y)| Cross::new((x + 8, y), 5, stroke));
                }
            }
            for p in &mine {
                let (px, py) = chart.backend_coord(&(p.1, at_floor(p.2)));
                main.draw_text(
                    &p.0.name,
                    &text_style(13, HPos::Left, VPos::Center),
                    (px + 9, py - 9),
                )?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(GREY)
            .label_font((FONT, 14))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()?;
        let note = format!(
            "{}, {} grains, V0 = {} mm/s, {} mm of travel, static_friction = {}; bars: ± 1 seed-noise SEM of the error; errors below {} % drawn at the floor{}",
            study.scene,
            study.grains,
            short(study.v0 * 1e3, 4),
            short(study.travel * 1e3, 4),
            study.reading(),
            short(y0 * 100.0, 2),
            if unstable.is_empty() {
                String::new()
            } else {
                format!("; unstable: {}", unstable.join(", "))
            }
        );
        foot.draw_text(&note, &text_style(13, HPos::Left, VPos::Top), (18, 8))?;
        Ok(())
    })?;
    Ok(Some(Plot {
        file: "accuracy.svg".into(),
        title,
        svg,
    }))
}

/// One panel per law: the largest stable Δt against e, one colour per μ
/// (solid, dots), the network estimate (dashed) and the pair's (grey), for
/// the first stiffness scaling of the map.
pub fn stability_map(points: &[MapPoint]) -> Result<String, String> {
    let first = points.first().map_or(1.0, |p| p.stiffness_scale);
    let points: Vec<MapPoint> = points
        .iter()
        .filter(|p| p.stiffness_scale == first)
        .cloned()
        .collect();
    let points = &points[..];
    let mut laws: Vec<ContactLaw> = Vec::new();
    for p in points {
        if !laws.contains(&p.law) {
            laws.push(p.law);
        }
    }
    let mut frictions: Vec<f64> = Vec::new();
    for p in points {
        if !frictions.contains(&p.mu) {
            frictions.push(p.mu);
        }
    }
    let values = points
        .iter()
        .flat_map(|p| [p.dt_stable, p.dt_network, p.dt_pair])
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi > 0.0) {
        return Err("no finite steps to draw".into());
    }
    let (y0, y1) = (lo * 0.8 * 1e6, hi * 1.25 * 1e6);
    let mut buf = String::new();
    {
        let width = 420 * laws.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut buf, (width, 420)).into_drawing_area();
        let err = |e: DrawingAreaErrorKind<std::io::Error>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let panels = root.split_evenly((1, laws.len().max(1)));
        for (area, &law) in panels.iter().zip(&laws) {
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{law} law, E x {first}: largest stable dt"),
                    ("sans-serif", 16),
                )
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..1.05f64, (y0..y1).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("restitution e")
                .y_desc("dt [µs]")
                .draw()
                .map_err(err)?;
            for (k, &mu) in frictions.iter().enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let mut row: Vec<&MapPoint> = points
                    .iter()
                    .filter(|p| p.law == law && p.mu == mu)
                    .collect();
                row.sort_by(|a, b| a.e.total_cmp(&b.e));
                let measured: Vec<(f64, f64)> =
                    row.iter().map(|p| (p.e, p.dt_stable * 1e6)).collect();
                chart
                    .draw_series(LineSeries::new(measured.clone(), color.stroke_width(2)))
                    .map_err(err)?
                    .label(format!("mu = {mu} measured"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                    });
                chart
                    .draw_series(
                        measured
                            .iter()
                            .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
                    )
                    .map_err(err)?;
                let estimate: Vec<(f64, f64)> =
                    row.iter().map(|p| (p.e, p.dt_network * 1e6)).collect();
                chart
                    .draw_series(DashedLineSeries::new(estimate, 4, 3, color.stroke_width(1)))
                    .map_err(err)?;
            }
            let mut pair: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.law == law && p.mu == frictions[frictions.len() - 1])
                .map(|p| (p.e, p.dt_pair * 1e6))
                .collect();
            pair.sort_by(|a, b| a.0.total_cmp(&b.0));
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series(LineSeries::new(pair, grey.stroke_width(1)))
                .map_err(err)?
                .label("one pair (dashed: network estimate)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], grey.stroke_width(1))
                });
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(buf)
}

/// Every plot the data allows, in report order.
pub fn all(data: &ReportData) -> Result<Vec<Plot>, PlotError> {
    let mut out = Vec::new();
    out.extend(force_velocity(data)?);
    out.extend(sensitivity(data)?);
    out.extend(tornado(data)?);
    out.extend(grid(data)?);
    out.extend(variants(data)?);
    out.extend(accuracy(data)?);
    if !data.stability.is_empty() {
        out.push(Plot {
            file: "stability.svg".into(),
            title: "Stability map: the largest stable dt against e".into(),
            svg: stability_map(&data.stability).map_err(PlotError)?,
        });
    }
    for s in &data.series {
        out.extend(series(s, data.series_axis)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speed_axis_is_logarithmic_from_a_decade() {
        assert_eq!(SpeedAxis::for_speeds(&[0.5, 1.0, 2.7]), SpeedAxis::Linear);
        assert_eq!(SpeedAxis::for_speeds(&[0.1, 1.0, 2.7]), SpeedAxis::Log);
        assert_eq!(SpeedAxis::for_speeds(&[2.7]), SpeedAxis::Linear);
        let log = SpeedAxis::Log;
        assert!((log.speed(log.at(0.1)) - 0.1).abs() < 1e-15);
        let (lo, hi) = log.range(&[0.1, 2.7]);
        assert!(lo < -1.0 && hi > 2.7f64.log10(), "{lo} {hi}");
        assert_eq!(SpeedAxis::Linear.range(&[1.0, 2.0]).0, 0.0);
        assert_eq!(SpeedAxis::Linear.ticks(0.0, 3.0), None);
        let ticks = log.ticks(lo, hi).unwrap();
        assert_eq!(ticks.len(), 5, "{ticks:?}");
        assert!((ticks[0] - 0.1).abs() < 1e-15 && (ticks[4] - 2.0).abs() < 1e-15);
    }
}
