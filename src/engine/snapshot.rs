//! Exact binary encodings of engine data: little-endian fields, a magic tag
//! with a format version in front and a checksum at the end, so that a
//! truncated or damaged record is detected instead of being read as data.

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
