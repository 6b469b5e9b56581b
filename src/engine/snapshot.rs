//! Exact binary encodings of engine data: little-endian fields, a magic tag
//! with a format version in front and a checksum at the end, so that a
//! truncated or damaged record is detected instead of being read as data.

use super::active::Adjacency;
use super::forces::ContactRecord;
use super::observe::{NetworkStats, Observations, OnlineStats, Sample};
use super::packing::Packing;
use super::{EngineError, ForceReport, SimConfig, StageTimings, World};

/// FNV-1a 64-bit hash of `bytes` (fast, stable across platforms and versions).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Writes fields of a record.
#[derive(Debug, Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// A record starting with the 4-byte `magic` tag and `version`.
    pub fn new(magic: &[u8; 4], version: u32) -> Encoder {
        let mut e = Encoder { buf: Vec::new() };
        e.buf.extend_from_slice(magic);
        e.u32(version);
        e
    }
    /// Append a u32.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Append a u64.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Append an f64, bit for bit.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    /// Append a slice of f64 with its length.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    /// Append bytes with their length.
    pub fn bytes(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.buf.extend_from_slice(v);
    }
    /// The finished record: the fields followed by their checksum.
    pub fn finish(mut self) -> Vec<u8> {
        let sum = fnv1a64(&self.buf);
        self.u64(sum);
        self.buf
    }
}

/// Reads the fields of a record written by [`Encoder`].
#[derive(Debug)]
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Decoder<'a> {
    /// Check magic, version and checksum of `record`.
    pub fn new(record: &'a [u8], magic: &[u8; 4], version: u32) -> Result<Decoder<'a>, String> {
        if record.len() < 16 {
            return Err(format!("record of {} bytes is too short", record.len()));
        }
        let (body, sum) = record.split_at(record.len() - 8);
        let stored = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
        if fnv1a64(body) != stored {
            return Err("checksum mismatch: the record is damaged".into());
        }
        if &body[..4] != magic {
            return Err(format!("not a {} record", String::from_utf8_lossy(magic)));
        }
        let mut d = Decoder { buf: body, pos: 4 };
        let v = d.u32()?;
        if v != version {
            return Err(format!(
                "format version {v}, this build reads version {version}"
            ));
        }
        Ok(d)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.buf.len() - self.pos < n {
            return Err("record ends early".into());
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Read a u32.
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    /// Read a u64.
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    /// Read an f64.
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// Read a length-prefixed slice of f64.
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.u64()? as usize;
        if n > (self.buf.len() - self.pos) / 8 {
            return Err("record ends early".into());
        }
        (0..n).map(|_| self.f64()).collect()
    }
    /// Read length-prefixed bytes.
    pub fn bytes(&mut self) -> Result<Vec<u8>, String> {
        let n = self.u64()? as usize;
        Ok(self.take(n)?.to_vec())
    }
    /// Fail unless every byte was read.
    pub fn end(self) -> Result<(), String> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(format!(
                "{} unread bytes at the end",
                self.buf.len() - self.pos
            ))
        }
    }
}

const WORLD_MAGIC: &[u8; 4] = b"GSWS";

/// Version of the world encoding; a checkpoint of another version is not read.
pub const WORLD_SNAPSHOT_VERSION: u32 = 2;

/// A key of a configuration, so that a checkpoint is only ever restored
/// into the run it was taken from.
pub fn config_key(config: &SimConfig) -> u64 {
    let json = serde_json::to_string(config).expect("a config serialises");
    fnv1a64(json.as_bytes()) ^ fnv1a64(super::MODEL_VERSION.as_bytes())
}

fn put_stats(e: &mut Encoder, s: &OnlineStats) {
    e.u64(s.count);
    e.f64(s.mean);
    e.f64(s.m2);
    e.f64(s.min);
    e.f64(s.max);
}

fn get_stats(d: &mut Decoder) -> Result<OnlineStats, String> {
    Ok(OnlineStats {
        count: d.u64()?,
        mean: d.f64()?,
        m2: d.f64()?,
        min: d.f64()?,
        max: d.f64()?,
    })
}

fn put_network(e: &mut Encoder, n: &NetworkStats) {
    e.f64(n.z);
    e.f64(n.rho);
    e.u64(n.nonrattlers as u64);
    e.u64(n.rattlers as u64);
}

fn get_network(d: &mut Decoder) -> Result<NetworkStats, String> {
    Ok(NetworkStats {
        z: d.f64()?,
        rho: d.f64()?,
        nonrattlers: d.u64()? as usize,
        rattlers: d.u64()? as usize,
    })
}

fn observation_stats(o: &mut Observations) -> [&mut OnlineStats; 11] {
    [
        &mut o.drag,
        &mut o.lift,
        &mut o.cell_z,
        &mut o.cell_rho,
        &mut o.cell_nonrattlers,
        &mut o.cell_rattlers,
        &mut o.roi_z,
        &mut o.roi_rho,
        &mut o.roi_nonrattlers,
        &mut o.roi_rattlers,
        &mut o.held_fraction,
    ]
}

fn u32_pairs(v: &[(u32, u32)]) -> Vec<u8> {
    v.iter()
        .flat_map(|&(a, b)| a.to_le_bytes().into_iter().chain(b.to_le_bytes()))
        .collect()
}

fn pairs_from(bytes: &[u8]) -> Result<Vec<(u32, u32)>, String> {
    if !bytes.len().is_multiple_of(8) {
        return Err("pair list of odd length".into());
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| {
            (
                u32::from_le_bytes(c[..4].try_into().expect("4 bytes")),
                u32::from_le_bytes(c[4..].try_into().expect("4 bytes")),
            )
        })
        .collect())
}

fn flags(v: &[bool]) -> Vec<u8> {
    v.iter().map(|&b| u8::from(b)).collect()
}

fn flags_from(bytes: &[u8], n: usize) -> Result<Vec<bool>, String> {
    if bytes.len() != n {
        return Err(format!("{} flags for {n} items", bytes.len()));
    }
    Ok(bytes.iter().map(|&b| b != 0).collect())
}

fn records(v: &[ContactRecord]) -> Vec<f64> {
    v.iter()
        .flat_map(|r| [r.fx, r.fy, r.arm_i, r.arm_j, r.x])
        .collect()
}

fn records_from(v: &[f64], n: usize) -> Result<Vec<ContactRecord>, String> {
    if v.len() != 5 * n {
        return Err(format!("{} record values for {n} contacts", v.len()));
    }
    Ok(v.chunks_exact(5)
        .map(|r| ContactRecord {
            fx: r[0],
            fy: r[1],
            arm_i: r[2],
            arm_j: r[3],
            x: r[4],
        })
        .collect())
}

impl World {
    /// The exact state of this run: everything that the following steps
    /// depend on, so that [`World::restore`] continues bit for bit.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut e = Encoder::new(WORLD_MAGIC, WORLD_SNAPSHOT_VERSION);
        e.u64(config_key(&self.config));
        e.u64(self.step);
        let g = &self.grains;
        for field in [&g.x, &g.y, &g.vx, &g.vy, &g.omega, &g.fx, &g.fy, &g.torque] {
            e.f64s(field);
        }
        e.bytes(&self.held.iter().map(|&h| u8::from(h)).collect::<Vec<_>>());
        e.f64(self.intruder.x);
        let c = &self.contacts;
        e.bytes(&u32_pairs(&c.pairs));
        e.f64s(&c.pair_history);
        let walls: Vec<(u32, u32)> = c.walls.iter().map(|&(i, w)| (i, w as u32)).collect();
        e.bytes(&u32_pairs(&walls));
        e.f64s(&c.wall_history);
        let intruder: Vec<(u32, u32)> = c.intruder.iter().map(|&i| (i, 0)).collect();
        e.bytes(&u32_pairs(&intruder));
        e.f64s(&c.intruder_history);
        e.f64s(&self.reference.x);
        e.f64s(&self.reference.y);
        e.f64(self.reference.intruder_x);
        let f = &self.last_force;
        e.f64(f.drag);
        e.f64(f.lift);
        e.f64(f.max_x);
        e.u64(f.max_x_grain as u64);
        e.f64(self.work);
        e.f64(self.initial_energy);
        e.u64(self.next_sample);
        e.u64(u64::from(self.forces_ready));
        let mut obs = self.observations.clone();
        for s in observation_stats(&mut obs) {
            put_stats(&mut e, s);
        }
        e.u64(obs.samples.len() as u64);
        for s in &obs.samples {
            e.f64(s.time);
            e.f64(s.intruder_x);
            e.f64(s.drag);
            e.f64(s.lift);
            put_network(&mut e, &s.cell);
            put_network(&mut e, &s.roi);
            e.f64(s.held_fraction);
        }
        let t = &self.timings;
        e.f64s(&[t.predict, t.neighbors, t.forces, t.kick, t.observe]);
        e.u64(t.rebuilds);
        // The active set: who sleeps, and the records their sums rest on.
        e.bytes(&flags(&self.active.awake));
        e.u64(self.active.integrated);
        e.f64(self.sleeping_displacement);
        e.f64s(&records(&c.pair_records));
        e.bytes(&flags(&c.pair_moved));
        e.f64s(&records(&c.wall_records));
        e.bytes(&flags(&c.wall_moved));
        e.f64s(&records(&c.intruder_records));
        e.finish()
    }

    /// Continue the run of `config` on `packing` from a [`World::snapshot`].
    /// A damaged snapshot, or one of another run, is an error.
    pub fn restore(
        config: SimConfig,
        packing: &Packing,
        bytes: &[u8],
    ) -> Result<World, EngineError> {
        let mut w = World::new(config, packing)?;
        w.read_snapshot(bytes).map_err(EngineError::Checkpoint)?;
        Ok(w)
    }

    fn read_snapshot(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut d = Decoder::new(bytes, WORLD_MAGIC, WORLD_SNAPSHOT_VERSION)?;
        if d.u64()? != config_key(&self.config) {
            return Err("it belongs to another configuration".into());
        }
        self.step = d.u64()?;
        let n = self.grains.len();
        let g = &mut self.grains;
        for field in [
            &mut g.x,
            &mut g.y,
            &mut g.vx,
            &mut g.vy,
            &mut g.omega,
            &mut g.fx,
            &mut g.fy,
            &mut g.torque,
        ] {
            *field = d.f64s()?;
            if field.len() != n {
                return Err(format!("{} grain values for {n} grains", field.len()));
            }
        }
        self.held = d.bytes()?.into_iter().map(|b| b != 0).collect();
        if self.held.len() != n {
            return Err("held flags of another grain count".into());
        }
        self.intruder.x = d.f64()?;
        let c = &mut self.contacts;
        c.pairs = pairs_from(&d.bytes()?)?;
        c.pair_history = d.f64s()?;
        c.walls = pairs_from(&d.bytes()?)?
            .into_iter()
            .map(|(i, w)| (i, w as u8))
            .collect();
        c.wall_history = d.f64s()?;
        c.intruder = pairs_from(&d.bytes()?)?
            .into_iter()
            .map(|(i, _)| i)
            .collect();
        c.intruder_history = d.f64s()?;
        let bad_index = c
            .pairs
            .iter()
            .any(|&(i, j)| i as usize >= n || j as usize >= n)
            || c.walls.iter().any(|&(i, w)| i as usize >= n || w > 3)
            || c.intruder.iter().any(|&i| i as usize >= n);
        if c.pairs.len() != c.pair_history.len()
            || c.walls.len() != c.wall_history.len()
            || c.intruder.len() != c.intruder_history.len()
            || bad_index
        {
            return Err("inconsistent contact lists".into());
        }
        self.reference.x = d.f64s()?;
        self.reference.y = d.f64s()?;
        self.reference.intruder_x = d.f64()?;
        self.last_force = ForceReport {
            drag: d.f64()?,
            lift: d.f64()?,
            max_x: d.f64()?,
            max_x_grain: d.u64()? as usize,
        };
        self.work = d.f64()?;
        self.initial_energy = d.f64()?;
        self.next_sample = d.u64()?;
        self.forces_ready = d.u64()? != 0;
        let mut obs = Observations::default();
        for s in observation_stats(&mut obs) {
            *s = get_stats(&mut d)?;
        }
        let count = d.u64()? as usize;
        if count > bytes.len() {
            return Err("sample count beyond the record".into());
        }
        for _ in 0..count {
            obs.samples.push(Sample {
                time: d.f64()?,
                intruder_x: d.f64()?,
                drag: d.f64()?,
                lift: d.f64()?,
                cell: get_network(&mut d)?,
                roi: get_network(&mut d)?,
                held_fraction: d.f64()?,
            });
        }
        self.observations = obs;
        let t = d.f64s()?;
        if t.len() != 5 {
            return Err("stage timings of another layout".into());
        }
        self.timings = StageTimings {
            predict: t[0],
            neighbors: t[1],
            forces: t[2],
            kick: t[3],
            observe: t[4],
            rebuilds: d.u64()?,
        };
        let awake = flags_from(&d.bytes()?, n)?;
        self.active.integrated = d.u64()?;
        self.sleeping_displacement = d.f64()?;
        let c = &mut self.contacts;
        c.pair_records = records_from(&d.f64s()?, c.pairs.len())?;
        c.pair_moved = flags_from(&d.bytes()?, c.pairs.len())?;
        c.wall_records = records_from(&d.f64s()?, c.walls.len())?;
        c.wall_moved = flags_from(&d.bytes()?, c.walls.len())?;
        c.intruder_records = records_from(&d.f64s()?, c.intruder.len())?;
        self.adjacency = Adjacency::build(n, &self.contacts);
        self.active.set_awake(awake);
        d.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_damage() {
        let mut e = Encoder::new(b"TEST", 3);
        e.u64(7);
        e.f64s(&[1.5, -0.0, f64::MIN_POSITIVE]);
        let rec = e.finish();
        let mut d = Decoder::new(&rec, b"TEST", 3).unwrap();
        assert_eq!(d.u64().unwrap(), 7);
        let v = d.f64s().unwrap();
        assert_eq!(v[1].to_bits(), (-0.0f64).to_bits());
        d.end().unwrap();
        let mut bad = rec.clone();
        bad[13] ^= 0x10;
        assert!(Decoder::new(&bad, b"TEST", 3)
            .unwrap_err()
            .contains("checksum"));
        assert!(Decoder::new(&rec, b"TEST", 4)
            .unwrap_err()
            .contains("version"));
    }
}
