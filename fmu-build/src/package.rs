//! The `.fmu` archive: a zip with the FMI 2.0 layout, written atomically.
//!
//! The archive is written to a hidden temporary file in the output directory and renamed
//! onto `<modelIdentifier>.fmu` only when it is complete, so a failed build leaves no
//! partial FMU, and a previous good FMU stays in place until the new one replaces it.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

/// One binary of an FMU: its folder under `binaries/` and its bytes.
#[derive(Debug, Clone)]
pub struct Binary {
    /// The platform folder (`linux64`, `win64`, `darwin64`, `aarch64-linux`,
    /// `x86_64-windows`, ...: [`crate::platform::folder`]).
    pub folder: String,
    /// The file name extension (`so`, `dll`, `dylib`).
    pub extension: &'static str,
    /// The built library, stored as `binaries/<folder>/<modelIdentifier>.<extension>`.
    pub bytes: Vec<u8>,
}

/// Everything that goes into one FMU.
#[derive(Debug, Clone)]
pub struct FmuContents {
    /// modelIdentifier: names the `.fmu`, and each binary inside it.
    pub model_identifier: String,
    /// The text of `modelDescription.xml`.
    pub model_description_xml: String,
    /// The binaries, one a platform folder (at least one).
    pub binaries: Vec<Binary>,
    /// Files under `resources/`, as (path relative to `resources/`, bytes).
    pub resources: Vec<(String, Vec<u8>)>,
    /// The text of `documentation/index.html`.
    pub documentation_html: String,
    /// More files, as (path in the archive, bytes), each under `extra/` or
    /// `documentation/` (the reference results of [`crate::lsref`]).
    pub extra_files: Vec<(String, Vec<u8>)>,
}

/// Path of the finished FMU for `model_identifier` in `out_dir`.
pub fn fmu_path(out_dir: &Path, model_identifier: &str) -> PathBuf {
    out_dir.join(format!("{model_identifier}.fmu"))
}

/// Deletes the temporary file unless [`TempFile::keep`] was called.
struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl TempFile {
    fn keep(mut self) {
        self.armed = false;
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Writes `<out_dir>/<modelIdentifier>.fmu` and returns its path.
///
/// On error nothing is left behind, and an existing FMU of the same name is untouched.
pub fn write_fmu(out_dir: &Path, contents: &FmuContents) -> Result<PathBuf, String> {
    let id = &contents.model_identifier;
    if contents.binaries.is_empty() {
        return Err(format!("{id}: no binary to package"));
    }
    for b in &contents.binaries {
        let safe = !b.folder.is_empty()
            && b.folder
                .bytes()
                .all(|c| c.is_ascii_alphanumeric() || c == b'_' || c == b'-');
        if !safe {
            return Err(format!("bad binaries folder {:?}", b.folder));
        }
    }
    fs::create_dir_all(out_dir).map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let final_path = fmu_path(out_dir, id);
    let temp = TempFile {
        path: out_dir.join(format!(".{id}.fmu.partial-{}", std::process::id())),
        armed: true,
    };
    let file = File::create(&temp.path)
        .map_err(|e| format!("cannot create {}: {e}", temp.path.display()))?;
    let ctx = |e: &dyn std::fmt::Display| format!("writing {}: {e}", final_path.display());

    let mut zip = ZipWriter::new(BufWriter::new(file));
    let dir = SimpleFileOptions::default().unix_permissions(0o755);
    let text = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let binary = text.unix_permissions(0o755);

    let add = |zip: &mut ZipWriter<_>, name: &str, opts, bytes: &[u8]| {
        zip.start_file(name, opts).map_err(|e| ctx(&e))?;
        zip.write_all(bytes).map_err(|e| ctx(&e))
    };
    add(
        &mut zip,
        "modelDescription.xml",
        text,
        contents.model_description_xml.as_bytes(),
    )?;
    zip.add_directory("binaries/", dir).map_err(|e| ctx(&e))?;
    for b in &contents.binaries {
        let folder = &b.folder;
        zip.add_directory(format!("binaries/{folder}/"), dir)
            .map_err(|e| ctx(&e))?;
        add(
            &mut zip,
            &format!("binaries/{folder}/{id}.{}", b.extension),
            binary,
            &b.bytes,
        )?;
    }
    zip.add_directory("resources/", dir).map_err(|e| ctx(&e))?;
    for (name, bytes) in &contents.resources {
        if name.starts_with('/') || name.split('/').any(|c| c == ".." || c.is_empty()) {
            return Err(format!("bad resource path {name:?}"));
        }
        add(&mut zip, &format!("resources/{name}"), text, bytes)?;
    }
    zip.add_directory("documentation/", dir)
        .map_err(|e| ctx(&e))?;
    add(
        &mut zip,
        "documentation/index.html",
        text,
        contents.documentation_html.as_bytes(),
    )?;
    let mut dirs: Vec<String> = vec!["documentation/".into()];
    for (name, bytes) in &contents.extra_files {
        let safe = !name.starts_with('/') && !name.split('/').any(|c| c == ".." || c.is_empty());
        if !safe || !(name.starts_with("extra/") || name.starts_with("documentation/")) {
            return Err(format!("bad extra file path {name:?}"));
        }
        let mut parent = String::new();
        for part in name
            .split('/')
            .collect::<Vec<_>>()
            .split_last()
            .map_or(&[][..], |(_, d)| d)
        {
            parent.push_str(part);
            parent.push('/');
            if !dirs.contains(&parent) {
                zip.add_directory(parent.as_str(), dir)
                    .map_err(|e| ctx(&e))?;
                dirs.push(parent.clone());
            }
        }
        add(&mut zip, name, text, bytes)?;
    }
    let writer = zip.finish().map_err(|e| ctx(&e))?;
    let file = writer.into_inner().map_err(|e| ctx(&e.error()))?;
    file.sync_all().map_err(|e| ctx(&e))?;
    drop(file);
    fs::rename(&temp.path, &final_path).map_err(|e| ctx(&e))?;
    temp.keep();
    Ok(final_path)
}

/// One model, designed and ready to package.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The variable table.
    pub description: fmi_layer::ModelDescription,
    /// `modelDescription.xml`.
    pub xml: String,
    /// Cargo package whose cdylib is the binary.
    pub crate_name: &'static str,
    /// Files under `resources/`.
    pub resources: Vec<(String, Vec<u8>)>,
    /// `documentation/index.html`.
    pub documentation_html: String,
    /// The reference results and their manifest ([`crate::lsref`]), as (archive path, bytes);
    /// empty when they do not apply to this build.
    pub extra_files: Vec<(String, Vec<u8>)>,
    /// An FMI 3.0 FMU ([`crate::fmi3`]): written to `<out>/fmi3/`, its binaries in the
    /// FMI 3.0 platform folders.
    pub fmi3: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    fn contents(lib: &[u8]) -> FmuContents {
        FmuContents {
            model_identifier: "Thing".into(),
            model_description_xml: "<fmiModelDescription/>\n".into(),
            binaries: vec![
                Binary {
                    folder: "linux64".into(),
                    extension: "so",
                    bytes: lib.to_vec(),
                },
                Binary {
                    folder: "win64".into(),
                    extension: "dll",
                    bytes: b"MZ fake".to_vec(),
                },
            ],
            resources: vec![("config.toml".into(), b"a = 1\n".to_vec())],
            documentation_html: "<html></html>\n".into(),
            extra_files: vec![
                ("extra/org.x/m.xml".into(), b"<m/>".to_vec()),
                ("documentation/x.txt".into(), b"x".to_vec()),
            ],
        }
    }

    #[test]
    fn writes_the_fmi_layout() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let p = write_fmu(&out, &contents(b"\x7fELF fake")).unwrap();
        assert_eq!(p, out.join("Thing.fmu"));
        let mut z = zip::ZipArchive::new(File::open(&p).unwrap()).unwrap();
        let mut names: Vec<String> = z.file_names().map(str::to_string).collect();
        names.sort();
        assert_eq!(
            names,
            [
                "binaries/",
                "binaries/linux64/",
                "binaries/linux64/Thing.so",
                "binaries/win64/",
                "binaries/win64/Thing.dll",
                "documentation/",
                "documentation/index.html",
                "documentation/x.txt",
                "extra/",
                "extra/org.x/",
                "extra/org.x/m.xml",
                "modelDescription.xml",
                "resources/",
                "resources/config.toml",
            ]
        );
        let mut so = Vec::new();
        z.by_name("binaries/linux64/Thing.so")
            .unwrap()
            .read_to_end(&mut so)
            .unwrap();
        assert_eq!(so, b"\x7fELF fake");
        let mut cfg = String::new();
        z.by_name("resources/config.toml")
            .unwrap()
            .read_to_string(&mut cfg)
            .unwrap();
        assert_eq!(cfg, "a = 1\n");
        // Only the finished FMU is left in the output directory.
        let left: Vec<_> = fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["Thing.fmu"]);
    }

    #[test]
    fn failure_leaves_previous_fmu_and_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        fs::create_dir_all(&out).unwrap();
        fs::write(out.join("Thing.fmu"), b"previous good FMU").unwrap();
        // No binary, or a folder that would escape binaries/.
        let mut c = contents(b"x");
        c.binaries.clear();
        let err = write_fmu(&out, &c).unwrap_err();
        assert!(err.contains("no binary to package"), "{err}");
        for bad in ["", "../x", "a/b", "linux64/"] {
            let mut c = contents(b"x");
            c.binaries[1].folder = bad.into();
            let err = write_fmu(&out, &c).unwrap_err();
            assert!(err.contains("bad binaries folder"), "{bad}: {err}");
        }
        // Bad resource path: fails after the temp file was created.
        let mut c = contents(b"x");
        c.resources.push(("../escape".into(), vec![]));
        assert!(
            write_fmu(&out, &c)
                .unwrap_err()
                .contains("bad resource path")
        );
        // Extra files only under extra/ or documentation/, never escaping them.
        for bad in [
            "resources/x",
            "extra/../x",
            "/extra/x",
            "extra//x",
            "binaries/linux64/x.so",
        ] {
            let mut c = contents(b"x");
            c.extra_files.push((bad.into(), vec![]));
            let e = write_fmu(&out, &c).unwrap_err();
            assert!(e.contains("bad extra file path"), "{bad}: {e}");
        }
        let left: Vec<_> = fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["Thing.fmu"]);
        assert_eq!(
            fs::read(out.join("Thing.fmu")).unwrap(),
            b"previous good FMU"
        );
    }
}
