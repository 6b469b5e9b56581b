//! The stability map in the store: `grainsweep stability --db` writes it,
//! `grainsweep report` reads it.

use super::{now_iso, Store, StoreError};
use crate::engine::contact_law::ContactLaw;
use crate::stability_map::{MapFailure, MapPoint};
use rusqlite::{params, Connection};

impl Store {
    /// Store the points of a map, each replacing the point of the same law,
    /// e, μ and stiffness scaling measured before; one transaction.
    pub fn save_stability_map(&mut self, points: &[MapPoint]) -> Result<(), StoreError> {
        let now = now_iso();
        let tx = self.conn.transaction()?;
        {
            let mut put = tx.prepare(
                "INSERT OR REPLACE INTO stability_map (law, e, mu, stiffness_scale, dt_pair, dt_network,
                     dt_network_bound, dt_network_in_run, dt_stable, dt_unstable, failure, trials, measured_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
            )?;
            for p in points {
                put.execute(params![
                    p.law.name(),
                    p.e,
                    p.mu,
                    p.stiffness_scale,
                    p.dt_pair,
                    p.dt_network,
                    p.dt_network_bound,
                    p.dt_network_in_run,
                    p.dt_stable,
                    p.dt_unstable.is_finite().then_some(p.dt_unstable),
                    p.failure.map_or("", |f| f.as_str()),
                    p.trials,
                    now
                ])?;
            }
        }
        tx.commit()?;
        Ok(())
    }
}

/// Every point of the stored map, by law, stiffness scaling, μ and e.
pub fn stability_map(conn: &Connection) -> rusqlite::Result<Vec<MapPoint>> {
    let mut stmt = conn.prepare(
        "SELECT law, e, mu, stiffness_scale, dt_pair, dt_network, dt_network_bound, dt_network_in_run,
                dt_stable, dt_unstable, failure, trials
         FROM stability_map ORDER BY law, stiffness_scale DESC, mu, e",
    )?;
    let rows = stmt.query_map([], |r| {
        let law: String = r.get(0)?;
        let law = ContactLaw::ALL
            .into_iter()
            .find(|l| l.name() == law)
            .ok_or_else(|| {
                rusqlite::Error::FromSqlConversionFailure(
                    0,
                    rusqlite::types::Type::Text,
                    format!("'{law}' is not a contact law").into(),
                )
            })?;
        let dt_network: f64 = r.get(5)?;
        let dt_stable: f64 = r.get(8)?;
        let dt_unstable: Option<f64> = r.get(9)?;
        Ok(MapPoint {
            law,
            e: r.get(1)?,
            mu: r.get(2)?,
            stiffness_scale: r.get(3)?,
            dt_pair: r.get(4)?,
            dt_network,
            dt_network_bound: r.get(6)?,
            dt_network_in_run: r.get(7)?,
            dt_stable,
            dt_unstable: dt_unstable.unwrap_or(f64::INFINITY),
            failure: {
                let word: String = r.get(10)?;
                match word.as_str() {
                    "" => None,
                    w => Some(MapFailure::parse(w).ok_or_else(|| {
                        rusqlite::Error::FromSqlConversionFailure(
                            10,
                            rusqlite::types::Type::Text,
                            format!("'{w}' is not a failure of the stability map").into(),
                        )
                    })?),
                }
            },
            measured_over_estimate: dt_stable / dt_network,
            trials: r.get(11)?,
        })
    })?;
    rows.collect()
}
