//! Fuzz bodies for the runner's input decoders: the FMU-archive check (before
//! anything is extracted) and the CSV reference reader. Mount as `mod runner` in a
//! binary that links flexjoint-run.

#![allow(dead_code)]

use std::io::Cursor;
use std::path::Path;

use flexjoint_run::import::{check_archive_reader, unsafe_entry_reason};
use flexjoint_run::reference::Reference;

/// Whether a `/`-separated entry name, joined to an extraction folder, stays inside
/// it (a lexical check, written here independently of the runner's).
fn stays_inside(name: &str) -> bool {
    if name.starts_with('/') || name.contains(['\\', '\0']) {
        return false;
    }
    // a drive letter (`C:`), which Windows resolves outside the folder
    let b = name.as_bytes();
    if b.len() >= 2 && b[1] == b':' && b[0].is_ascii_alphabetic() {
        return false;
    }
    let mut depth = 0usize;
    for part in name.split('/') {
        match part {
            "" | "." => {}
            ".." => match depth.checked_sub(1) {
                Some(d) => depth = d,
                None => return false,
            },
            _ => depth += 1,
        }
    }
    true
}

/// Fuzz body: `data` as an FMU file. Asserts: no panic; an error has a message naming
/// the file; an accepted archive has a `modelDescription.xml` and no entry that would
/// leave the extraction folder or is a symbolic link. Also checks the entry-name rule
/// on `data` itself as a name. Returns whether the archive was accepted.
pub fn archive(data: &[u8]) -> bool {
    let name = String::from_utf8_lossy(data);
    if unsafe_entry_reason(&name).is_none() {
        assert!(
            stays_inside(&name),
            "entry name {name:?} accepted but escapes"
        );
    }
    let path = Path::new("fuzz.fmu");
    match check_archive_reader(Cursor::new(data), path) {
        Err(e) => {
            assert!(e.contains("fuzz.fmu"), "{e}");
            false
        }
        Ok(()) => {
            let mut zip = zip::ZipArchive::new(Cursor::new(data)).expect("accepted: a zip");
            assert!(zip.index_for_name("modelDescription.xml").is_some());
            for i in 0..zip.len() {
                let e = zip.by_index_raw(i).expect("accepted: every entry reads");
                assert!(!e.is_symlink(), "accepted a symbolic link {:?}", e.name());
                assert!(
                    stays_inside(e.name()),
                    "accepted an escaping entry {:?}",
                    e.name()
                );
            }
            true
        }
    }
}

/// Fuzz body: `data` as a `csv:FILE` reference table (and, when it is not a `csv:`
/// spec, as a reference spec on the command line). Asserts: no panic; an error names
/// the file; an accepted table has strictly increasing finite times, finite values,
/// and evaluates, everywhere, to a finite value between its smallest and largest
/// sample. Returns whether the table was accepted.
pub fn reference(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    if !text.starts_with("csv") {
        if let Ok(r) = text.parse::<Reference>() {
            for t in [-1.0, 0.0, 0.25, 1.0, 1e9] {
                assert!(r.at(t).abs() <= r.max_abs(), "{text:?} at {t}");
            }
        }
    }
    let path = Path::new("fuzz.csv");
    let table = match Reference::from_csv_str(text, path) {
        Err(e) => {
            assert!(e.contains("fuzz.csv"), "{e}");
            return false;
        }
        Ok(r) => r,
    };
    let Reference::Table { t, v } = &table else {
        panic!("from_csv_str gave {table:?}");
    };
    assert!(!t.is_empty() && t.len() == v.len());
    assert!(t.iter().chain(v).all(|x| x.is_finite()));
    assert!(t.windows(2).all(|w| w[0] < w[1]));
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(table.max_abs(), lo.abs().max(hi.abs()));
    let mut probes = vec![t[0] - 1.0, t[t.len() - 1] + 1.0];
    for w in t.windows(2) {
        probes.extend([w[0], w[0] + (w[1] - w[0]) / 3.0, w[0] / 2.0 + w[1] / 2.0]);
    }
    for x in probes.into_iter().filter(|x| x.is_finite()) {
        let y = table.at(x);
        assert!(
            y.is_finite() && lo <= y && y <= hi,
            "{y} at t = {x}, samples in [{lo}, {hi}]"
        );
    }
    true
}
