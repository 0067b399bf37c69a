//! Reference signals `u_m(t)` for the reference model: `square:AMP:PERIOD`,
//! `sine:AMP:HZ`, `step:AMP` and `csv:FILE`.

use std::path::Path;
use std::str::FromStr;

/// A reference signal.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// `+amp` for the first half of each period, `-amp` for the second (s).
    Square {
        /// Amplitude (rad).
        amp: f64,
        /// Period (s).
        period: f64,
    },
    /// `amp sin(2 pi hz t)`.
    Sine {
        /// Amplitude (rad).
        amp: f64,
        /// Frequency (Hz).
        hz: f64,
    },
    /// `amp` for `t >= 0`.
    Step {
        /// Amplitude (rad).
        amp: f64,
    },
    /// Samples `(t, value)` from a CSV file, linearly interpolated, held before the
    /// first and after the last sample.
    Table {
        /// Strictly increasing times (s).
        t: Vec<f64>,
        /// Values (rad).
        v: Vec<f64>,
    },
}

impl Reference {
    /// The value at time `t` (s).
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Reference::Square { amp, period } => {
                if (t / period).rem_euclid(1.0) < 0.5 {
                    *amp
                } else {
                    -*amp
                }
            }
            Reference::Sine { amp, hz } => amp * (std::f64::consts::TAU * hz * t).sin(),
            Reference::Step { amp } => {
                if t >= 0.0 {
                    *amp
                } else {
                    0.0
                }
            }
            Reference::Table { t: ts, v } => {
                if t <= ts[0] {
                    return v[0];
                }
                let last = ts.len() - 1;
                if t >= ts[last] {
                    return v[last];
                }
                // first index with ts[i] > t (i >= 1)
                let i = ts.partition_point(|&x| x <= t);
                let (t0, t1, v0, v1) = (ts[i - 1], ts[i], v[i - 1], v[i]);
                // halves and a convex combination: no overflow for any finite samples
                // (`v1 - v0` of +-1e308 was infinite; found by fuzzing, docs/fuzzing.md)
                let w = ((t / 2.0 - t0 / 2.0) / (t1 / 2.0 - t0 / 2.0)).clamp(0.0, 1.0);
                // the rounding of the two products can leave the segment by an ulp (54 and
                // 54 gave 54.00000000000001 at w = 1/3; found by fuzzing): clamped to it,
                // which changes no value that was inside
                (v0 * (1.0 - w) + v1 * w).clamp(v0.min(v1), v0.max(v1))
            }
        }
    }

    /// The largest `|value|` the signal takes.
    pub fn max_abs(&self) -> f64 {
        match self {
            Reference::Square { amp, .. }
            | Reference::Sine { amp, .. }
            | Reference::Step { amp } => amp.abs(),
            Reference::Table { v, .. } => v.iter().fold(0.0, |m, x| m.max(x.abs())),
        }
    }

    /// Read a `csv:FILE` table: two numeric columns `t,value` per line; blank lines,
    /// lines starting with `#` and one non-numeric header line are skipped.
    pub fn from_csv(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read reference file {}: {e}", path.display()))?;
        Self::from_csv_str(&text, path)
    }

    /// [`Reference::from_csv`] of the file's text; `path` only names it in the messages.
    /// (The fuzz target `runner_reference` calls it on bytes in memory.)
    pub fn from_csv_str(text: &str, path: &Path) -> Result<Self, String> {
        let (mut t, mut v) = (Vec::new(), Vec::new());
        let mut header_seen = false;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut cols = line.split([',', ';', '\t', ' ']).filter(|s| !s.is_empty());
            let (a, b) = (cols.next(), cols.next());
            let parsed = match (a, b) {
                (Some(a), Some(b)) => a
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .zip(b.trim().parse::<f64>().ok()),
                _ => None,
            };
            match parsed {
                Some((ti, vi)) if ti.is_finite() && vi.is_finite() => {
                    if let Some(&prev) = t.last() {
                        if ti <= prev {
                            return Err(format!(
                                "{}:{}: times must increase strictly ({ti} after {prev})",
                                path.display(),
                                n + 1
                            ));
                        }
                    }
                    t.push(ti);
                    v.push(vi);
                }
                None if !header_seen && t.is_empty() => header_seen = true,
                _ => {
                    return Err(format!(
                        "{}:{}: expected two finite numbers `t,value`, got `{line}`",
                        path.display(),
                        n + 1
                    ));
                }
            }
        }
        if t.is_empty() {
            return Err(format!("{}: no samples", path.display()));
        }
        Ok(Reference::Table { t, v })
    }
}

fn num(s: &str, what: &str, spec: &str) -> Result<f64, String> {
    let x: f64 = s
        .parse()
        .map_err(|_| format!("reference `{spec}`: {what} `{s}` is not a number"))?;
    if !x.is_finite() {
        return Err(format!("reference `{spec}`: {what} must be finite"));
    }
    Ok(x)
}

/// The largest frequency of a `sine:AMP:HZ` reference (1 MHz): `2 pi HZ t` stays finite
/// for every `|t| < 2.8e301` s.
pub const MAX_SINE_HZ: f64 = 1e6;

impl FromStr for Reference {
    type Err = String;

    fn from_str(spec: &str) -> Result<Self, String> {
        let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
        let parts: Vec<&str> = if rest.is_empty() {
            Vec::new()
        } else {
            rest.split(':').collect()
        };
        let usage = "expected square:AMP:PERIOD, sine:AMP:HZ, step:AMP or csv:FILE";
        match (kind, parts.as_slice()) {
            ("square", [a, p]) => {
                let period = num(p, "PERIOD", spec)?;
                if period <= 0.0 {
                    return Err(format!("reference `{spec}`: PERIOD must be > 0"));
                }
                Ok(Reference::Square {
                    amp: num(a, "AMP", spec)?,
                    period,
                })
            }
            ("sine", [a, f]) => {
                let hz = num(f, "HZ", spec)?;
                if hz < 0.0 {
                    return Err(format!("reference `{spec}`: HZ must be >= 0"));
                }
                // 2 pi HZ t overflowed to inf (sin: NaN) for a huge HZ at an ordinary t
                // (found by the runner_reference fuzzer: sine:1:3e302 at t = 1e9); no
                // sampled loop follows a reference faster than this anyway
                if hz > MAX_SINE_HZ {
                    return Err(format!(
                        "reference `{spec}`: HZ must be at most {MAX_SINE_HZ:e} (a sampled loop cannot follow a faster sine)"
                    ));
                }
                Ok(Reference::Sine {
                    amp: num(a, "AMP", spec)?,
                    hz,
                })
            }
            ("step", [a]) => Ok(Reference::Step {
                amp: num(a, "AMP", spec)?,
            }),
            ("csv", _) if !rest.is_empty() => Reference::from_csv(Path::new(rest)),
            _ => Err(format!("bad reference `{spec}`: {usage}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_evaluates() {
        let sq: Reference = "square:0.5:10".parse().unwrap();
        assert_eq!(sq.at(0.0), 0.5);
        assert_eq!(sq.at(4.999), 0.5);
        assert_eq!(sq.at(5.0), -0.5);
        assert_eq!(sq.at(10.0), 0.5);
        let s: Reference = "sine:2:0.25".parse().unwrap();
        assert!((s.at(1.0) - 2.0).abs() < 1e-12);
        let st: Reference = "step:0.3".parse().unwrap();
        assert_eq!(st.at(7.0), 0.3);
        for bad in [
            "square:1",
            "square:a:1",
            "square:1:0",
            "sine:1",
            "ramp:1",
            "step:",
            "csv:",
            "step:inf",
            "sine:1:3e302",
            "sine:1:1.000001e6",
        ] {
            assert!(bad.parse::<Reference>().is_err(), "{bad}");
        }
        // the fastest sine accepted is finite wherever the fuzz target evaluates it
        let fast: Reference = "sine:1:1e6".parse().unwrap();
        for t in [-1.0, 0.0, 0.25, 1.0, 1e9] {
            assert!(fast.at(t).abs() <= 1.0, "{}", fast.at(t));
        }
    }

    #[test]
    fn csv_table_interpolates() {
        let dir = std::env::temp_dir().join(format!("fjr-ref-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("r.csv");
        std::fs::write(&f, "t,value\n0,0\n1,1\n# c\n3,-1\n").unwrap();
        let r: Reference = format!("csv:{}", f.display()).parse().unwrap();
        assert_eq!(r.at(-1.0), 0.0);
        assert!((r.at(0.5) - 0.5).abs() < 1e-12);
        assert!((r.at(2.0) - 0.0).abs() < 1e-12);
        assert_eq!(r.at(9.0), -1.0);
        std::fs::write(&f, "0,0\n0,1\n").unwrap();
        assert!(format!("csv:{}", f.display()).parse::<Reference>().is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn extreme_samples_interpolate_without_overflow() {
        let p = Path::new("r.csv");
        let r = Reference::from_csv_str("0,-1e308\n1,1e308\n", p).unwrap();
        for (t, want) in [(0.5, 0.0), (0.25, -0.5e308), (1.0 / 3.0, -1e308 / 3.0)] {
            let y = r.at(t);
            assert!((y - want).abs() <= 1e-12 * 1e308, "{y} at {t}");
        }
        let r = Reference::from_csv_str("-1e308,0\n1e308,1\n", p).unwrap();
        assert!((r.at(0.0) - 0.5).abs() < 1e-12, "{}", r.at(0.0));
        assert!((r.at(5e307) - 0.75).abs() < 1e-12, "{}", r.at(5e307));
        // a flat segment is flat: the convex combination rounded to 54.00000000000001
        let r = Reference::from_csv_str("0,54\n2,54\n5,42\n", p).unwrap();
        for t in [2.0 / 3.0, 0.5, 1.0 / 3.0, 1e-9] {
            assert_eq!(r.at(t), 54.0, "at {t}");
        }
        // ordinary tables: the same values as before
        let r = Reference::from_csv_str("0,0\n1,1\n3,-1\n", p).unwrap();
        assert!((r.at(0.5) - 0.5).abs() < 1e-15 && (r.at(2.0) - 0.0).abs() < 1e-15);
    }
}
