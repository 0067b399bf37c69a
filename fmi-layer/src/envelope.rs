//! The serialized FMU-state envelope (`fmi2SerializeFMUstate`).
//!
//! Layout, all integers little-endian:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `b"UDFMI2ST"` |
//! | 8 | 4 | format version `u32` (= [`FORMAT_VERSION`]) |
//! | 12 | 4 | GUID length `g` in bytes (`u32`) |
//! | 16 | g | GUID, UTF-8 |
//! | 16+g | 8 | payload length `p` (`u64`) |
//! | 24+g | 1 | FMI state code (0 Instantiated, 1 InitializationMode, 2 StepComplete, 3 Error, 4 Terminated) |
//! | 25+g | 8 | start time (`f64` bits, from `fmi2SetupExperiment`) |
//! | 33+g | 1 | stop time defined (0/1) |
//! | 34+g | 8 | stop time (`f64` bits; 0 when undefined) |
//! | 42+g | p | the model's [`Model::serialize`](crate::Model::serialize) payload |
//! | 42+g+p | 4 | CRC-32 (IEEE 802.3, reflected, as zlib/PNG) of every preceding byte |
//!
//! Checks on decoding, in this order, each with its own message: minimum
//! length, magic, version, exact total length (truncated / trailing bytes),
//! checksum, GUID, layer fields, then the model's own `deserialize`.

use crate::bytes::{Reader, put_f64, put_u8, put_u32, put_u64};

/// Magic bytes at the start of every serialized FMU state.
pub const MAGIC: [u8; 8] = *b"UDFMI2ST";
/// Version of the envelope layout; bump on any change.
pub const FORMAT_VERSION: u32 = 1;

/// Fixed size of the layer fields.
const LAYER_FIELDS: usize = 1 + 8 + 1 + 8;
/// Smallest possible blob: magic, version, GUID length, payload length, layer fields, CRC.
const MIN_LEN: usize = 8 + 4 + 4 + 8 + LAYER_FIELDS + 4;

/// The FMI state of an instance as the envelope stores it: one byte per state.
/// Implemented by each FMI version's state machine (e.g. `fmi2::state::FmiState`), so
/// that this module knows no FMI version.
pub(crate) trait StateCode: Copy + Sized {
    /// The byte stored for this state.
    fn code(self) -> u8;
    /// The state of a stored byte; `None` for a byte no restorable state has.
    fn from_code(code: u8) -> Option<Self>;
}

/// The layer's part of an instance state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LayerState<S> {
    pub state: S,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

/// CRC-32 lookup tables for slicing by 8, computed at compile time: `CRC_TABLES[0]` is
/// the byte-wise table, `CRC_TABLES[k][i]` the CRC of byte `i` followed by `k` zero bytes.
/// (Hand-written rather than the `crc32fast` crate to keep the FMU binaries
/// dependency-free. Eight bytes a step: an FMU state is checksummed at every
/// serialization, which hosts and the fuzzers' oracles do at every step or call.)
const CRC_TABLES: [[u32; 256]; 8] = {
    let mut t = [[0u32; 256]; 8];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut i = 0;
    while i < 256 {
        let mut k = 1;
        while k < 8 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xff) as usize];
            k += 1;
        }
        i += 1;
    }
    t
};

/// CRC-32 (IEEE) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let t = &CRC_TABLES;
    let mut c = !0u32;
    let mut chunks = bytes.chunks_exact(8);
    for b in &mut chunks {
        let lo = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) ^ c;
        let hi = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        c = t[7][(lo & 0xff) as usize]
            ^ t[6][((lo >> 8) & 0xff) as usize]
            ^ t[5][((lo >> 16) & 0xff) as usize]
            ^ t[4][(lo >> 24) as usize]
            ^ t[3][(hi & 0xff) as usize]
            ^ t[2][((hi >> 8) & 0xff) as usize]
            ^ t[1][((hi >> 16) & 0xff) as usize]
            ^ t[0][(hi >> 24) as usize];
    }
    for &b in chunks.remainder() {
        c = t[0][((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// Build the envelope around `payload` (tests; the instances use [`encode_into`]).
#[cfg(test)]
pub(crate) fn encode<S: StateCode>(guid: &str, layer: &LayerState<S>, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    encode_into(&mut out, guid, layer, |p| p.extend_from_slice(payload));
    seal(&mut out);
    out
}

/// Build the envelope but its CRC-32 ([`seal`] appends it) in `out` (cleared first),
/// the payload written in place by `payload` (no copy of it, and no allocation when
/// `out` has room).
pub(crate) fn encode_into<S: StateCode>(
    out: &mut Vec<u8>,
    guid: &str,
    layer: &LayerState<S>,
    payload: impl FnOnce(&mut Vec<u8>),
) {
    out.clear();
    // (room for a typical model's state: one allocation, not a doubling series)
    out.reserve(MIN_LEN + guid.len() + 1024);
    out.extend_from_slice(&MAGIC);
    put_u32(out, FORMAT_VERSION);
    put_u32(
        out,
        u32::try_from(guid.len()).expect("GUID longer than 4 GiB"),
    );
    out.extend_from_slice(guid.as_bytes());
    let length_at = out.len();
    put_u64(out, 0);
    put_u8(out, layer.state.code());
    put_f64(out, layer.start_time);
    put_u8(out, u8::from(layer.stop_time.is_some()));
    put_f64(out, layer.stop_time.unwrap_or(0.0));
    let payload_at = out.len();
    payload(out);
    let n = (out.len() - payload_at) as u64;
    out[length_at..length_at + 8].copy_from_slice(&n.to_le_bytes());
}

/// Append the CRC-32 of everything [`encode_into`] wrote: the envelope is complete.
pub(crate) fn seal(out: &mut Vec<u8>) {
    let crc = crc32(out);
    put_u32(out, crc);
}

/// Check the envelope and split it into the layer fields and the model payload.
pub(crate) fn decode<'a, S: StateCode>(
    bytes: &'a [u8],
    guid: &str,
) -> Result<(LayerState<S>, &'a [u8]), String> {
    if bytes.len() < MIN_LEN {
        return Err(format!(
            "truncated FMU state: {} bytes, a valid one has at least {MIN_LEN}",
            bytes.len()
        ));
    }
    let mut r = Reader::new(bytes);
    if r.take(8, "magic")? != MAGIC {
        return Err("not a serialized FMU state of this layer (bad magic bytes)".to_string());
    }
    let version = r.u32("format version")?;
    if version != FORMAT_VERSION {
        return Err(format!(
            "unsupported FMU state format version {version} (this FMU reads version {FORMAT_VERSION})"
        ));
    }
    let guid_len = r.u32("GUID length")? as usize;
    // Total length implied by the header; computed without overflow on garbage.
    let expected = |payload_len: u64| -> Option<u64> {
        (MIN_LEN as u64)
            .checked_add(guid_len as u64)?
            .checked_add(payload_len)
    };
    if guid_len > bytes.len() - MIN_LEN {
        return Err(format!(
            "truncated or corrupted FMU state: GUID length {guid_len} exceeds the {} bytes given",
            bytes.len()
        ));
    }
    let blob_guid = r.take(guid_len, "GUID")?;
    let payload_len = r.u64("payload length")?;
    match expected(payload_len) {
        Some(n) if n == bytes.len() as u64 => {}
        Some(n) if n > bytes.len() as u64 => {
            return Err(format!(
                "truncated FMU state: header announces {n} bytes, {} given",
                bytes.len()
            ));
        }
        Some(n) => {
            return Err(format!(
                "FMU state has {} trailing bytes (header announces {n} bytes, {} given)",
                bytes.len() as u64 - n,
                bytes.len()
            ));
        }
        None => return Err("corrupted FMU state: absurd payload length".to_string()),
    }
    let body = &bytes[..bytes.len() - 4];
    let stored = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().expect("4 bytes"));
    let actual = crc32(body);
    if stored != actual {
        return Err(format!(
            "corrupted FMU state: checksum mismatch (stored {stored:08x}, computed {actual:08x})"
        ));
    }
    if blob_guid != guid.as_bytes() {
        return Err(format!(
            "FMU state belongs to another model: GUID {} (this instance: {guid})",
            String::from_utf8_lossy(blob_guid)
        ));
    }
    let code = r.u8("FMI state")?;
    let state = S::from_code(code)
        .ok_or_else(|| format!("corrupted FMU state: invalid FMI state code {code}"))?;
    let start_time = r.f64("start time")?;
    let stop_defined = r.bool("stop time defined")?;
    let stop = r.f64("stop time")?;
    // One encoding per state: an undefined stop time is stored as +0.0 (found by the
    // plant_state fuzz target: any bytes there were accepted and re-serialized as 0).
    if !stop_defined && stop.to_bits() != 0 {
        return Err(format!(
            "corrupted FMU state: stop time {stop} stored but marked undefined"
        ));
    }
    if !start_time.is_finite() || !stop.is_finite() {
        return Err(format!(
            "corrupted FMU state: start time {start_time} and stop time {stop} must be finite"
        ));
    }
    let payload = r.take(payload_len as usize, "payload")?;
    Ok((
        LayerState {
            state,
            start_time,
            stop_time: stop_defined.then_some(stop),
        },
        payload,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A state machine of the tests' own (the envelope knows no FMI version).
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum FmiState {
        Instantiated,
        StepComplete,
    }

    impl StateCode for FmiState {
        fn code(self) -> u8 {
            self as u8
        }
        fn from_code(code: u8) -> Option<Self> {
            [FmiState::Instantiated, FmiState::StepComplete]
                .get(usize::from(code))
                .copied()
        }
    }

    #[test]
    fn crc_of_known_vector() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    /// The slicing-by-8 CRC is the byte-wise one (the definition, bit by bit) for every
    /// length around the 8-byte steps and for state-sized inputs.
    #[test]
    fn sliced_crc_is_the_bitwise_crc() {
        fn bitwise(bytes: &[u8]) -> u32 {
            let mut c = !0u32;
            for &b in bytes {
                c ^= u32::from(b);
                for _ in 0..8 {
                    c = if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    };
                }
            }
            !c
        }
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let data: Vec<u8> = (0..2100)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect();
        for n in (0..40).chain([255, 256, 257, 683, 995, 2048, 2100]) {
            for start in 0..3 {
                let s = &data[start..start + n.min(data.len() - start)];
                assert_eq!(crc32(s), bitwise(s), "{n} bytes from {start}");
            }
        }
        assert_eq!(crc32(&[0xff; 64]), bitwise(&[0xff; 64]));
    }

    #[test]
    fn round_trip_and_every_flipped_byte_refused() {
        let layer = LayerState {
            state: FmiState::StepComplete,
            start_time: -0.0,
            stop_time: Some(1.5),
        };
        let blob = encode("{g}", &layer, &[1, 2, 3, 4]);
        let (l, p) = decode::<FmiState>(&blob, "{g}").unwrap();
        assert_eq!(l, layer);
        assert!(l.start_time.is_sign_negative());
        assert_eq!(p, &[1, 2, 3, 4]);
        for i in 0..blob.len() {
            for bit in 0..8 {
                let mut b = blob.clone();
                b[i] ^= 1 << bit;
                assert!(decode::<FmiState>(&b, "{g}").is_err(), "byte {i} bit {bit}");
            }
        }
        for n in 0..blob.len() {
            assert!(
                decode::<FmiState>(&blob[..n], "{g}").is_err(),
                "truncated to {n}"
            );
        }
        assert!(
            decode::<FmiState>(&blob, "{h}")
                .unwrap_err()
                .contains("GUID")
        );
    }

    /// Re-seal a blob after editing it (a valid CRC, so the field checks are reached).
    fn reseal(mut b: Vec<u8>) -> Vec<u8> {
        let n = b.len();
        let crc = crc32(&b[..n - 4]);
        b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    #[test]
    fn one_encoding_per_state_and_finite_times() {
        let layer = LayerState {
            state: FmiState::Instantiated,
            start_time: 0.0,
            stop_time: None,
        };
        let blob = encode("{g}", &layer, &[7]);
        assert_eq!(decode(&blob, "{g}").unwrap().0, layer);
        // the stop-time field of an undefined stop time: offsets 34 + g .. 42 + g
        let at = 34 + 3;
        for bits in [1u64, (-0.0f64).to_bits(), 90f64.to_bits()] {
            let mut b = blob.clone();
            b[at..at + 8].copy_from_slice(&bits.to_le_bytes());
            let e = decode::<FmiState>(&reseal(b), "{g}").unwrap_err();
            assert!(e.contains("marked undefined"), "{e}");
        }
        for (start, stop) in [
            (f64::NAN, None),
            (f64::INFINITY, None),
            (0.0, Some(f64::NAN)),
        ] {
            let l = LayerState {
                state: FmiState::Instantiated,
                start_time: start,
                stop_time: stop,
            };
            let e = decode::<FmiState>(&encode("{g}", &l, &[7]), "{g}").unwrap_err();
            assert!(e.contains("must be finite"), "{e}");
        }
    }
}
