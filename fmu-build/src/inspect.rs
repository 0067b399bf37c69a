//! `fmu-build --inspect FMU...`: the checks of [`crate::binary`] on the binaries inside
//! an FMU that is already built (by this fmu-build or not), one result per binary.

use std::io::Read;
use std::path::Path;

use crate::binary;
use crate::platform::{self, FmiVersion, Platform};

/// The platforms a binaries folder of an FMU of `version` holds.
pub fn platforms_of_folder(version: FmiVersion, folder: &str) -> Option<Vec<Platform>> {
    if version == FmiVersion::Fmi2 && folder == platform::DARWIN64 {
        return Some(vec![Platform::X86_64Darwin, Platform::Aarch64Darwin]);
    }
    Platform::ALL
        .into_iter()
        .find(|&p| platform::folder(version, p) == Some(folder))
        .map(|p| vec![p])
}

/// One binary of an FMU: its archive name, and its report lines or why it fails a check.
pub type BinaryReport = (String, Result<Vec<String>, String>);

/// Each binary of the FMU at `path`, checked. The FMI version is read from
/// `modelDescription.xml`.
pub fn fmu(path: &Path) -> Result<Vec<BinaryReport>, String> {
    let file =
        std::fs::File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| format!("{} is not a zip archive: {e}", path.display()))?;
    let mut md = String::new();
    zip.by_name("modelDescription.xml")
        .and_then(|mut f| Ok(f.read_to_string(&mut md)?))
        .map_err(|e| format!("{}: no readable modelDescription.xml: {e}", path.display()))?;
    let version = if md.contains("fmiVersion=\"3.0\"") {
        FmiVersion::Fmi3
    } else if md.contains("fmiVersion=\"2.0\"") {
        FmiVersion::Fmi2
    } else {
        return Err(format!("{}: neither FMI 2.0 nor FMI 3.0", path.display()));
    };
    let names: Vec<String> = zip
        .file_names()
        .filter(|n| n.starts_with("binaries/") && !n.ends_with('/'))
        .map(str::to_string)
        .collect();
    let mut out = Vec::new();
    for name in names {
        let folder = name.split('/').nth(1).unwrap_or("");
        let report = match platforms_of_folder(version, folder) {
            None => Err(format!("unknown platform folder {folder:?}")),
            Some(expected) => {
                let mut bytes = Vec::new();
                zip.by_name(&name)
                    .and_then(|mut f| Ok(f.read_to_end(&mut bytes)?))
                    .map_err(|e| format!("cannot read: {e}"))
                    .and_then(|_| {
                        // a darwin64 binary may hold one slice or both
                        let slices = binary::inspect(&bytes, &expected).or_else(|e| {
                            expected
                                .iter()
                                .find_map(|&p| binary::inspect(&bytes, &[p]).ok())
                                .filter(|_| expected.len() > 1)
                                .ok_or(e)
                        })?;
                        slices
                            .iter()
                            .map(|s| binary::check_slice(s, version).map(|()| binary::describe(s)))
                            .collect()
                    })
            }
        };
        out.push((name, report));
    }
    if out.is_empty() {
        return Err(format!("{}: no binary in it", path.display()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_map_back_to_platforms() {
        use FmiVersion::*;
        assert_eq!(
            platforms_of_folder(Fmi2, "linux64"),
            Some(vec![Platform::X86_64Linux])
        );
        assert_eq!(
            platforms_of_folder(Fmi2, "win64"),
            Some(vec![Platform::X86_64Windows])
        );
        assert_eq!(
            platforms_of_folder(Fmi2, "darwin64").map(|v| v.len()),
            Some(2)
        );
        assert_eq!(
            platforms_of_folder(Fmi2, "aarch64-darwin"),
            Some(vec![Platform::Aarch64Darwin])
        );
        assert_eq!(platforms_of_folder(Fmi3, "linux64"), None);
        assert_eq!(
            platforms_of_folder(Fmi3, "x86_64-windows"),
            Some(vec![Platform::X86_64Windows])
        );
        assert_eq!(platforms_of_folder(Fmi2, "x86_64-darwin"), None);
    }
}
