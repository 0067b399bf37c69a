//! The FMU archive before and while it is unpacked: [`check_archive`] refuses every
//! entry that could land outside the extraction folder before anything is extracted
//! (`..` components, absolute paths, drive letters, backslashes, NUL bytes, symbolic
//! links); [`fmi_version`] reads `fmiVersion` without unpacking; `import3` unpacks an
//! FMI 3.0 archive into a fresh temporary folder and parses its description (removed
//! with the [`super::Fmu`]); `fmi2_platform_tuple_binary` places an FMI 2.0 aarch64
//! binary where the `fmi` crate looks for it.

use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Component, Path};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi3::import::Fmi3Import;
use fmi::schema::traits::FmiModelDescription;
use fmi::traits::FmiImport;

/// Why an entry name is refused, or `None` if it stays inside the extraction folder.
pub fn unsafe_entry_reason(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        return Some("empty name");
    }
    if name.contains('\0') {
        return Some("NUL byte in the name");
    }
    if name.contains('\\') {
        return Some("backslash in the name");
    }
    if name.starts_with('/') {
        return Some("absolute path");
    }
    let b = name.as_bytes();
    if b.len() >= 2 && b[1] == b':' && b[0].is_ascii_alphabetic() {
        return Some("drive letter");
    }
    for c in Path::new(name).components() {
        match c {
            Component::ParentDir => return Some("`..` component"),
            Component::RootDir | Component::Prefix(_) => return Some("absolute path"),
            Component::CurDir | Component::Normal(_) => {}
        }
    }
    None
}

/// Refuse a path that is not a file, and an archive with any entry that could be
/// written outside the extraction folder (see [`unsafe_entry_reason`]) or that is a
/// symbolic link. Reads only the central directory (no decompression).
pub fn check_archive(path: &Path) -> Result<(), String> {
    if !path.is_file() {
        return Err(format!(
            "FMU {} does not exist or is not a file",
            path.display()
        ));
    }
    let file = File::open(path).map_err(|e| format!("cannot open FMU {}: {e}", path.display()))?;
    check_archive_reader(file, path)
}

/// The FMI major version of the FMU at `path` (its `modelDescription.xml`'s
/// `fmiVersion`, read without unpacking), after [`check_archive`]: 2 or 3, anything
/// else refused. Every FMU the runner opens goes through here first.
pub fn fmi_version(path: &Path) -> Result<u8, String> {
    check_archive(path)?;
    let md = fmi::import::peek_descr_path(path).map_err(|e| {
        format!(
            "cannot read the modelDescription.xml of {}: {e}",
            path.display()
        )
    })?;
    match md.version_string().split('.').next() {
        Some("2") => Ok(2),
        Some("3") => Ok(3),
        _ => Err(format!(
            "{}: fmiVersion \"{}\" is neither FMI 2.0 nor FMI 3.0",
            path.display(),
            md.version_string()
        )),
    }
}

/// [`check_archive`] of an archive already open as `reader`; `path` only names it in
/// the messages. (The fuzz target `runner_archive` calls it on bytes in memory.)
pub fn check_archive_reader<R: Read + Seek>(reader: R, path: &Path) -> Result<(), String> {
    let mut zip = zip::ZipArchive::new(reader)
        .map_err(|e| format!("{} is not an FMU (zip) archive: {e}", path.display()))?;
    for i in 0..zip.len() {
        let entry = zip
            .by_index_raw(i)
            .map_err(|e| format!("{}: bad archive entry {i}: {e}", path.display()))?;
        let name = entry.name().to_string();
        let reason = unsafe_entry_reason(&name).or_else(|| {
            if entry.is_symlink() {
                Some("symbolic link")
            } else if entry.enclosed_name().is_none() {
                Some("escapes the extraction folder")
            } else {
                None
            }
        });
        if let Some(r) = reason {
            return Err(format!(
                "refusing FMU {}: archive entry `{}` would escape the extraction folder ({r})",
                path.display(),
                name.escape_debug()
            ));
        }
    }
    if zip.by_name("modelDescription.xml").is_err() {
        return Err(format!(
            "{} is not an FMU: no modelDescription.xml at the archive root",
            path.display()
        ));
    }
    Ok(())
}

/// `modelDescription.xml` as the `fmi` crate's FMI 3 schema (fmi-schema 0.8.0) can read
/// it. That schema refuses two things FMI 3.0 allows and every FMU with units has
/// ("unknown field"): it names the ampere and kelvin exponents of `<BaseUnit>` `a` and
/// `k` where the standard writes `A` and `K`, and it has no `unit` / `displayUnit`
/// attributes on `<Float64>`. This renames the two exponents inside `<BaseUnit>` and
/// drops the two unit attributes inside `<Float64>` in the copy that is parsed (the
/// runner uses no unit; the file on disk is untouched).
pub fn fmi3_schema_workaround(xml: &str) -> String {
    fn drop_attr(tag: &str, attr: &str) -> String {
        let key = format!(" {attr}=\"");
        let mut t = tag.to_string();
        while let Some(i) = t.find(&key) {
            let after = i + key.len();
            match t[after..].find('"') {
                Some(j) => t.replace_range(i..after + j + 1, ""),
                None => break,
            }
        }
        t
    }
    let mut out = String::with_capacity(xml.len());
    let mut rest = xml;
    loop {
        let next = [("<BaseUnit", 0), ("<Float64 ", 1)]
            .iter()
            .filter_map(|(p, k)| rest.find(p).map(|i| (i, *k)))
            .min();
        let Some((i, kind)) = next else { break };
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        let end = tail.find('>').map_or(tail.len(), |j| j + 1);
        let tag = &tail[..end];
        if kind == 0 {
            out.push_str(&tag.replace(" A=\"", " a=\"").replace(" K=\"", " k=\""));
        } else {
            out.push_str(&drop_attr(&drop_attr(tag, "unit"), "displayUnit"));
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

/// Unpack an FMI 3 FMU into a fresh temporary directory and parse its description
/// (through [`fmi3_schema_workaround`]), as `fmi::import::from_path` does otherwise
/// (every FMI 3.0 FMU the runner opens).
pub(crate) fn import3(path: &Path) -> Result<Fmi3Import, String> {
    let file = File::open(path).map_err(|e| e.to_string())?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| e.to_string())?;
    let dir = tempfile::Builder::new()
        .prefix("fmi-rs")
        .tempdir()
        .map_err(|e| e.to_string())?;
    archive.extract(dir.path()).map_err(|e| e.to_string())?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml"))
        .map_err(|e| e.to_string())?;
    Fmi3Import::new(dir, &fmi3_schema_workaround(&xml)).map_err(|e| e.to_string())
}

/// FMI 2.0 on aarch64 Linux: the `fmi` crate loads `binaries/linux64/` there (the
/// convention of older exporters), where FMI 2.0.4 names the platform tuple folder
/// `binaries/aarch64-linux/` (and `linux64` means x86_64). An FMU that has the tuple
/// folder gets that binary put where the crate looks, in the extraction folder only.
/// Elsewhere nothing to do.
pub(crate) fn fmi2_platform_tuple_binary(
    import: &Fmi2Import,
    model_identifier: &str,
) -> Result<(), String> {
    if !(cfg!(target_os = "linux") && cfg!(target_arch = "aarch64")) {
        return Ok(());
    }
    let dir = import.archive_path().join("binaries");
    let file = format!("{model_identifier}.so");
    let tuple = dir.join("aarch64-linux").join(&file);
    if !tuple.is_file() {
        return Ok(());
    }
    let linux64 = dir.join("linux64");
    std::fs::create_dir_all(&linux64)
        .and_then(|()| std::fs::copy(&tuple, linux64.join(&file)))
        .map(|_| ())
        .map_err(|e| format!("cannot place binaries/aarch64-linux/{file} for loading: {e}"))
}

#[cfg(test)]
mod tests {
    use super::{fmi3_schema_workaround, unsafe_entry_reason};

    #[test]
    fn fmi3_schema_workaround_touches_only_base_units_and_float64_units() {
        let xml = r#"<Unit name="A"><BaseUnit A="1"/></Unit><Unit name="K"><BaseUnit K="1" s="-1"/></Unit><Float64 name="u" unit="A" A="x" displayUnit="mA" start="0"/><Int32 name="n" unit="1"/>"#;
        assert_eq!(
            fmi3_schema_workaround(xml),
            r#"<Unit name="A"><BaseUnit a="1"/></Unit><Unit name="K"><BaseUnit k="1" s="-1"/></Unit><Float64 name="u" A="x" start="0"/><Int32 name="n" unit="1"/>"#
        );
    }

    #[test]
    fn entry_names() {
        for ok in [
            "modelDescription.xml",
            "binaries/linux64/UdeSmcController.so",
            "resources/",
            "./a/b",
            "a/..b/c",
        ] {
            assert_eq!(unsafe_entry_reason(ok), None, "{ok}");
        }
        for bad in [
            "../../x",
            "a/../../x",
            "/etc/passwd",
            "C:/x",
            "a\\..\\..\\x",
            "a/b/..",
            "",
            "x\0y",
        ] {
            assert!(unsafe_entry_reason(bad).is_some(), "{bad:?}");
        }
    }
}
