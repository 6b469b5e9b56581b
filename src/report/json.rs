//! Tables as JSON: `{"name", "title", "notes", "columns": [{"key", "unit"}],
//! "rows": [{key: value}]}` with the database's values (null where none).

use super::data::ReportData;
use super::tables::{Table, Value};
use serde_json::{json, Map, Value as Json};

fn value(v: &Value) -> Json {
    match v {
        Value::Missing | Value::Blank => Json::Null,
        Value::Text(s) => Json::String(s.clone()),
        Value::Int(i) => json!(i),
        // A NaN or infinity has no JSON form: null.
        Value::Real(x) => serde_json::Number::from_f64(*x).map_or(Json::Null, Json::Number),
    }
}

/// One table as a JSON value.
pub fn table(t: &Table) -> Json {
    let columns: Vec<Json> = t
        .columns
        .iter()
        .map(|c| json!({"key": c.key, "unit": c.raw_unit}))
        .collect();
    let rows: Vec<Json> = t
        .rows
        .iter()
        .map(|r| {
            let obj: Map<String, Json> = t
                .columns
                .iter()
                .zip(r)
                .map(|(c, v)| (c.key.clone(), value(v)))
                .collect();
            Json::Object(obj)
        })
        .collect();
    json!({
        "name": t.name,
        "title": t.title,
        "notes": t.notes,
        "columns": columns,
        "rows": rows,
    })
}

/// The whole report: the campaign and every table.
pub fn report(data: &ReportData, ts: &[Table]) -> Json {
    let c = &data.campaign;
    let numerics: Vec<Json> = c
        .numerics
        .iter()
        .map(|n| json!({"law": n.law, "dt_s": n.dt}))
        .collect();
    let velocities: Vec<f64> = c.velocities.iter().map(|v| v * 1000.0).collect();
    json!({
        "campaign": {
            "name": c.name,
            "description": c.description,
            "database": c.db_name,
            "scene": c.scene,
            "grains": c.grains,
            "travel_m": c.travel,
            "velocities_mm_s": velocities,
            "seeds": c.seeds,
            "numerics": numerics,
            "other_campaigns": c.other_campaigns,
        },
        "tables": ts.iter().map(table).collect::<Vec<_>>(),
    })
}

/// Pretty JSON text with a final newline.
pub fn to_text(v: &Json) -> String {
    let mut s = serde_json::to_string_pretty(v).expect("JSON values serialise");
    s.push('\n');
    s
}
