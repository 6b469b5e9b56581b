//! The layouts the text, Markdown and SVG exporters share: the heat map of
//! the one-at-a-time effects (its columns, rows and cells with their
//! labels) and the 2D maps of a grid sweep. Each exporter only draws them.

use super::data::{Effect, GridRow, Numerics, ReportData};
use super::numbers::{exact, short};

/// A column of the heat map: one numerics and V0.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatColumn<'a> {
    /// Numerics.
    pub numerics: &'a Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// V0, and the numerics when the campaign has several.
    pub label: String,
    /// The column's first effect, which holds its base ⟨F⟩.
    pub base: Option<&'a Effect>,
}

/// A row of the heat map: one level of one coefficient.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatRow<'a> {
    /// The coefficient.
    pub coefficient: &'a str,
    /// Its level.
    pub level: f64,
    /// Its base value, if known.
    pub base_value: Option<f64>,
    /// 'mu_gi = 2.4 (base 1.8)'.
    pub label: String,
}

/// The heat map of the one-at-a-time effects: rows in the effects' order,
/// columns by law, time step and V0.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap<'a> {
    /// The columns.
    pub columns: Vec<HeatColumn<'a>>,
    /// The rows.
    pub rows: Vec<HeatRow<'a>>,
    effects: &'a [Effect],
}

impl<'a> HeatMap<'a> {
    /// The heat map of `data`'s effects.
    pub fn of(data: &'a ReportData) -> HeatMap<'a> {
        let effects = &data.effects;
        let several = data.campaign.numerics.len() > 1;
        let mut columns: Vec<HeatColumn> = Vec::new();
        for e in effects {
            if !columns
                .iter()
                .any(|c| *c.numerics == e.numerics && c.v0 == e.v0)
            {
                columns.push(HeatColumn {
                    numerics: &e.numerics,
                    v0: e.v0,
                    v0_mm_s: e.v0_mm_s,
                    label: column_label(&e.numerics, e.v0_mm_s, several),
                    base: Some(e),
                });
            }
        }
        columns.sort_by(|a, b| {
            a.numerics
                .law
                .cmp(&b.numerics.law)
                .then(a.numerics.dt.total_cmp(&b.numerics.dt))
                .then(a.v0.total_cmp(&b.v0))
        });
        let mut rows: Vec<HeatRow> = Vec::new();
        for e in effects {
            if !rows
                .iter()
                .any(|r| r.coefficient == e.coefficient && r.level == e.level)
            {
                rows.push(HeatRow {
                    coefficient: &e.coefficient,
                    level: e.level,
                    base_value: e.base_value,
                    label: row_label(&e.coefficient, e.level, e.base_value),
                });
            }
        }
        HeatMap {
            columns,
            rows,
            effects,
        }
    }

    /// The effect of a row's level in a column, if there is one.
    pub fn cell(&self, row: &HeatRow, column: &HeatColumn) -> Option<&'a Effect> {
        self.effects.iter().find(|e| {
            e.coefficient == row.coefficient
                && e.level == row.level
                && e.numerics == *column.numerics
                && e.v0 == column.v0
        })
    }
}

/// The label of a heat map column: V0, and the numerics when they vary.
fn column_label(n: &Numerics, v0_mm_s: f64, several_numerics: bool) -> String {
    if several_numerics {
        format!("{} {} {}", short(v0_mm_s, 6), n.law, exact(n.dt))
    } else {
        short(v0_mm_s, 6)
    }
}

/// The label of a heat map row (and of a tornado bar).
pub fn row_label(coefficient: &str, level: f64, base: Option<f64>) -> String {
    match base {
        Some(b) => format!("{coefficient} = {} (base {})", exact(level), exact(b)),
        None => format!("{coefficient} = {}", exact(level)),
    }
}

/// One 2D map of the grid sweep: the grid points of one numerics and V0,
/// the first grid axis along the rows, the second along the columns.
#[derive(Debug, Clone, PartialEq)]
pub struct GridMap<'a> {
    /// The coefficient along the rows.
    pub row_axis: &'a str,
    /// The coefficient along the columns.
    pub col_axis: &'a str,
    /// Numerics of the map.
    pub numerics: Numerics,
    /// Intruder speed [m/s].
    pub v0: f64,
    /// Intruder speed [mm/s].
    pub v0_mm_s: f64,
    /// The values of the row axis, ascending, each once.
    pub row_values: Vec<f64>,
    /// The values of the column axis, ascending, each once.
    pub col_values: Vec<f64>,
    /// The grid points of the map, in the grid's order.
    pub cells: Vec<&'a GridRow>,
}

impl<'a> GridMap<'a> {
    /// The grid point at row value `row` and column value `col`, if it has a result.
    pub fn cell(&self, row: f64, col: f64) -> Option<&'a GridRow> {
        self.cells
            .iter()
            .copied()
            .find(|g| g.value(self.row_axis) == Some(row) && g.value(self.col_axis) == Some(col))
    }
}

/// The grid sweep as 2D maps, one per numerics and V0 in the grid's order;
/// None unless the grid has exactly two axes.
pub fn grid_maps(data: &ReportData) -> Option<Vec<GridMap<'_>>> {
    let [row_axis, col_axis] = data.grid_axes.as_slice() else {
        return None;
    };
    let mut maps: Vec<GridMap> = Vec::new();
    for g in &data.grid {
        if maps
            .iter()
            .any(|m| m.numerics == g.numerics && m.v0 == g.v0)
        {
            continue;
        }
        let cells: Vec<&GridRow> = data
            .grid
            .iter()
            .filter(|c| c.numerics == g.numerics && c.v0 == g.v0)
            .collect();
        let axis_values = |axis: &str| {
            let mut values: Vec<f64> = cells.iter().filter_map(|c| c.value(axis)).collect();
            values.sort_by(|a, b| a.total_cmp(b));
            values.dedup();
            values
        };
        maps.push(GridMap {
            row_axis,
            col_axis,
            numerics: g.numerics.clone(),
            v0: g.v0,
            v0_mm_s: g.v0_mm_s,
            row_values: axis_values(row_axis),
            col_values: axis_values(col_axis),
            cells,
        });
    }
    Some(maps)
}

/// Rows of a series to print: evenly spaced, the last one included.
pub fn series_rows(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let step = n.div_ceil(max - 1);
    let mut rows: Vec<usize> = (0..n).step_by(step).collect();
    if rows.last() != Some(&(n - 1)) {
        rows.push(n - 1);
    }
    rows
}
