//! Exact binary records of engine data (snapshots, packings): a 4-byte magic
//! tag and a format version in front, the value in postcard's compact
//! encoding (an f64 is its 8 bytes, so it round-trips bit for bit), and a
//! CRC-32 of everything before it at the end, so that a truncated or damaged
//! record is detected instead of being read as data.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Bytes in front of the value: the magic tag and the format version.
const HEADER: usize = 8;
/// Bytes of the checksum at the end.
const CHECKSUM: usize = 4;

/// FNV-1a 64-bit hash of `bytes` (stable across platforms and versions: job
/// ids and packing keys are made of it, so it must never change).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The record of `value`: `magic`, `version`, the value, its checksum.
pub fn encode<T: Serialize + ?Sized>(magic: &[u8; 4], version: u32, value: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + 1024);
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    let mut out = postcard::to_extend(value, out).expect("engine data serialises");
    let sum = crc32fast::hash(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// The value of a record written by [`encode`] with the same `magic` and
/// `version`. The header is read first, so that a record of another format
/// version is named as such rather than as damaged.
pub fn decode<T: DeserializeOwned>(
    record: &[u8],
    magic: &[u8; 4],
    version: u32,
) -> Result<T, String> {
    if record.len() < HEADER + CHECKSUM {
        return Err(format!("record of {} bytes is too short", record.len()));
    }
    if &record[..4] != magic {
        return Err(format!("not a {} record", String::from_utf8_lossy(magic)));
    }
    let found = u32::from_le_bytes(record[4..8].try_into().expect("4 bytes"));
    if found != version {
        return Err(format!(
            "format version {found}, this build reads version {version} only"
        ));
    }
    let (body, sum) = record.split_at(record.len() - CHECKSUM);
    let stored = u32::from_le_bytes(sum.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != stored {
        return Err("checksum mismatch: the record is damaged".into());
    }
    let (value, rest) = postcard::take_from_bytes::<T>(&body[HEADER..])
        .map_err(|e| format!("cannot decode the record: {e}"))?;
    if !rest.is_empty() {
        return Err(format!("{} unread bytes at the end", rest.len()));
    }
    Ok(value)
}

/// Writes a record in the fixed little-endian layout of packing records
/// (format 1; stored packings are expensive to build and are kept in
/// existing databases, so they keep the layout they were written with).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_damage() {
        let value = (7u64, vec![1.5, -0.0, f64::MIN_POSITIVE, f64::NAN], true);
        let rec = encode(b"TEST", 3, &value);
        let back: (u64, Vec<f64>, bool) = decode(&rec, b"TEST", 3).unwrap();
        assert_eq!(back.0, 7);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.1), bits(&value.1));
        assert!(back.2);
        let mut bad = rec.clone();
        bad[13] ^= 0x10;
        let err = decode::<(u64, Vec<f64>, bool)>(&bad, b"TEST", 3).unwrap_err();
        assert!(err.contains("checksum"), "{err}");
        let err = decode::<(u64, Vec<f64>, bool)>(&rec, b"TEST", 4).unwrap_err();
        assert!(err.contains("format version 3"), "{err}");
        let err = decode::<(u64, Vec<f64>, bool)>(&rec, b"PACK", 3).unwrap_err();
        assert!(err.contains("not a PACK record"), "{err}");
        let err = decode::<(u64, Vec<f64>, bool)>(&rec[..rec.len() - 9], b"TEST", 3).unwrap_err();
        assert!(err.contains("checksum"), "{err}");
    }
}
