//! Little-endian byte helpers for [`Model::serialize`](crate::Model::serialize) /
//! [`Model::deserialize`](crate::Model::deserialize) (and for the layer's own
//! FMU-state envelope). Reals are stored as their IEEE-754 bit patterns, so a
//! round trip is bit-exact (NaN payloads and `-0.0` included).

/// Append a `u8`.
pub fn put_u8(out: &mut Vec<u8>, v: u8) {
    out.push(v);
}

/// Append a `bool` as one byte (0 or 1).
pub fn put_bool(out: &mut Vec<u8>, v: bool) {
    out.push(u8::from(v));
}

/// Append a `u32`, little-endian.
pub fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Append an `i32`, little-endian.
pub fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Append a `u64`, little-endian.
pub fn put_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Append an `f64` as its bit pattern, little-endian.
pub fn put_f64(out: &mut Vec<u8>, v: f64) {
    put_u64(out, v.to_bits());
}

/// Append a slice of `f64` (length as `u64`, then the values).
pub fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
    put_u64(out, v.len() as u64);
    // one resize and a store per value (not a capacity check and a copy per value)
    let start = out.len();
    out.resize(start + 8 * v.len(), 0);
    for (b, x) in out[start..].chunks_exact_mut(8).zip(v) {
        b.copy_from_slice(&x.to_bits().to_le_bytes());
    }
}

/// Append a string (byte length as `u32`, then UTF-8 bytes).
///
/// # Panics
/// If the string is longer than `u32::MAX` bytes.
pub fn put_str(out: &mut Vec<u8>, s: &str) {
    put_u32(
        out,
        u32::try_from(s.len()).expect("string longer than 4 GiB"),
    );
    out.extend_from_slice(s.as_bytes());
}

/// Reads what the `put_*` functions wrote; every read fails cleanly (with a
/// message naming what was being read) instead of panicking on short input.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Start reading at the beginning of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, pos: 0 }
    }

    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not yet consumed.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// Take the next `n` raw bytes.
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if self.remaining() < n {
            return Err(format!(
                "truncated: {what} needs {n} bytes at offset {}, only {} left",
                self.pos,
                self.remaining()
            ));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const K: usize>(&mut self, what: &str) -> Result<[u8; K], String> {
        let mut a = [0u8; K];
        a.copy_from_slice(self.take(K, what)?);
        Ok(a)
    }

    /// Read a `u8`.
    pub fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.array::<1>(what)?[0])
    }

    /// Read a `bool`; any byte other than 0 or 1 is an error.
    pub fn bool(&mut self, what: &str) -> Result<bool, String> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("{what}: invalid boolean byte {b}")),
        }
    }

    /// Read a `u32`.
    pub fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    /// Read an `i32`.
    pub fn i32(&mut self, what: &str) -> Result<i32, String> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }

    /// Read a `u64`.
    pub fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    /// Read an `f64` (bit pattern).
    pub fn f64(&mut self, what: &str) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64(what)?))
    }

    /// Read a slice written by [`put_f64s`].
    pub fn f64s(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let n = self.u64(what)?;
        let n = usize::try_from(n)
            .ok()
            .filter(|n| n.checked_mul(8).is_some_and(|b| b <= self.remaining()))
            .ok_or_else(|| format!("truncated: {what} claims {n} reals"))?;
        (0..n).map(|_| self.f64(what)).collect()
    }

    /// Read a string written by [`put_str`].
    pub fn str(&mut self, what: &str) -> Result<&'a str, String> {
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        std::str::from_utf8(b).map_err(|_| format!("{what}: not UTF-8"))
    }

    /// Succeeds only if everything was consumed.
    pub fn finish(&self) -> Result<(), String> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(format!(
                "{} unexpected trailing bytes at offset {}",
                self.remaining(),
                self.pos
            ))
        }
    }
}
