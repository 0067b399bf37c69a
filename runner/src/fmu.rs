//! The controller FMU, loaded from the `.fmu` file through the `fmi` crate (FMI 2.0 or
//! FMI 3.0 co-simulation, import side; the version is the `fmiVersion` of its
//! `modelDescription.xml`).
//!
//! FMI 3.0: the FMU is instantiated for co-simulation without event mode and without
//! early return; its array variables (`x_hat`, `e_hat`, ...) are read whole and named
//! element by element (`x_hat[1]`, ...) as the FMI 2.0 FMU names its scalars, so the log
//! and everything after it do not depend on the version.
//!
//! Before anything is extracted, [`check_archive`] reads the archive's central
//! directory and refuses every entry that could land outside the extraction folder
//! (`..` components, absolute paths, drive letters, backslashes, NUL bytes, symbolic
//! links). Only then does `fmi` extract the archive into a fresh temporary directory
//! (removed when the [`ControllerFmu`] is dropped).

use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Component, Path};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement, Variability};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::{Fmi3Error, Fmi3Res};
use fmi::schema::traits::FmiModelDescription;
use fmi::traits::FmiImport;

/// The `modelIdentifier` the runner expects.
pub const MODEL_IDENTIFIER: &str = "UdeSmcController";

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

/// What a model variable is, as far as the runner is concerned.
#[derive(Debug, Clone, PartialEq)]
pub struct VarInfo {
    /// Name in `modelDescription.xml`.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Causality.
    pub causality: Causality,
    /// Real / Float64 (`true`) or Integer / Int32 (`false`); other types are not used.
    pub real: bool,
    /// Number of values: 1 for a scalar, the product of the dimensions of an FMI 3
    /// array variable.
    pub len: usize,
    /// `variability="tunable"`: may be set during the run (the live scope's tuning).
    pub tunable: bool,
}

thread_local! {
    /// This thread's FMU messages while [`capture_messages`] runs (`None`: not capturing).
    static CAPTURED: std::cell::RefCell<Option<Vec<String>>> = const { std::cell::RefCell::new(None) };
}

/// Run `f` with the FMU messages logged on this thread (through the `log` backend's
/// [`capture_message`]) kept instead of printed: `f`'s result and the messages. Used off
/// the real-time thread, where the FMU's reason for a refusal is wanted as text.
pub fn capture_messages<R>(f: impl FnOnce() -> R) -> (R, Vec<String>) {
    CAPTURED.with(|c| *c.borrow_mut() = Some(Vec::new()));
    let r = f();
    let messages = CAPTURED.with(|c| c.borrow_mut().take()).unwrap_or_default();
    (r, messages)
}

/// For the `log` backends: keep `message` if this thread is inside
/// [`capture_messages`] (then `true`: do not print it). Allocation-free when it is not.
pub fn capture_message(message: &std::fmt::Arguments<'_>) -> bool {
    CAPTURED.with(|c| match c.try_borrow_mut() {
        Ok(mut c) => match c.as_mut() {
            Some(v) => {
                v.push(message.to_string());
                true
            }
            None => false,
        },
        Err(_) => false,
    })
}

/// Status of an FMU call: `Ok` only for `fmi2OK` (a warning counts as a failure).
fn strict(call: &str, r: Result<Fmi2Res, Fmi2Error>) -> Result<(), String> {
    match r {
        Ok(Fmi2Res::OK) => Ok(()),
        Ok(other) => Err(format!("{call} returned fmi2{other:?} (not fmi2OK)")),
        Err(e) => Err(format!("{call} returned fmi2{e:?}")),
    }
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
/// (also used for FMI 3 plants, [`crate::slave3`]).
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

/// Status of an FMI 3 call: `Ok` only for `fmi3OK`.
fn strict3(call: &str, r: Result<Fmi3Res, Fmi3Error>) -> Result<(), String> {
    match r {
        Ok(Fmi3Res::OK) => Ok(()),
        Ok(other) => Err(format!("{call} returned fmi3{other:?} (not fmi3OK)")),
        Err(e) => Err(format!("{call} returned fmi3{e:?}")),
    }
}

/// The instance, of one FMI version or the other (each variant frees its instance
/// before its library is unloaded: fields drop in order).
enum Inst {
    V2 {
        inst: Box<InstanceCS>,
        import: Box<Fmi2Import>,
    },
    V3 {
        inst: Box<fmi::fmi3::instance::InstanceCS>,
        import: Box<Fmi3Import>,
    },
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

/// The controller FMU instance with the value references the loop uses.
pub struct ControllerFmu {
    inst: Inst,
    vars: Vec<VarInfo>,
    in_vrs: [u32; 2],
    out_vrs: Vec<u32>,
    /// Number of values [`Self::exchange`] gets (arrays count all their elements).
    n_out: usize,
    out_names: Vec<String>,
    terminated: bool,
}

impl std::fmt::Debug for ControllerFmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerFmu")
            .field("out_names", &self.out_names)
            .finish_non_exhaustive()
    }
}

/// Outputs read every period, in this order (those the FMU has).
const OUTPUTS_FIXED: [&str; 2] = ["u", "y_m"];

impl ControllerFmu {
    /// Check, unpack and instantiate the FMU at `path` (co-simulation).
    pub fn open(path: &Path) -> Result<Self, String> {
        match fmi_version(path)? {
            2 => Self::open2(path),
            _ => Self::open3(path),
        }
    }

    fn open2(path: &Path) -> Result<Self, String> {
        let import: Fmi2Import = fmi::import::from_path(path)
            .map_err(|e| format!("cannot import FMU {}: {e}", path.display()))?;
        fmi2_platform_tuple_binary(&import, MODEL_IDENTIFIER)?;
        let md = import.model_description();
        let cs = md
            .co_simulation
            .as_ref()
            .ok_or_else(|| format!("{} has no CoSimulation interface", path.display()))?;
        if cs.model_identifier != MODEL_IDENTIFIER {
            return Err(format!(
                "{} is `{}`, not the {MODEL_IDENTIFIER} controller FMU",
                path.display(),
                cs.model_identifier
            ));
        }
        let vars: Vec<VarInfo> = md
            .model_variables
            .variables
            .iter()
            .filter_map(|v| {
                let real = match v.elem {
                    ScalarVariableElement::Real(_) => true,
                    ScalarVariableElement::Integer(_) => false,
                    _ => return None,
                };
                Some(VarInfo {
                    name: v.name.clone(),
                    vr: v.value_reference,
                    causality: v.causality.clone(),
                    real,
                    len: 1,
                    tunable: v.variability == Some(Variability::Tunable),
                })
            })
            .collect();
        let find = |name: &str, c: Causality| -> Result<u32, String> {
            vars.iter()
                .find(|v| v.name == name && v.real && v.causality == c)
                .map(|v| v.vr)
                .ok_or_else(|| {
                    format!(
                        "{}: no Real {c:?} variable `{name}` (is this a single-input single-output UdeSmcController?)",
                        path.display()
                    )
                })
        };
        let in_vrs = [find("y", Causality::Input)?, find("u_m", Causality::Input)?];
        let mut out_vrs = Vec::new();
        let mut out_names = Vec::new();
        for n in OUTPUTS_FIXED {
            out_vrs.push(find(n, Causality::Output)?);
            out_names.push(n.to_string());
        }
        for prefix in ["x_hat[", "e_hat[", "sigma"] {
            for v in vars.iter().filter(|v| {
                v.real && v.causality == Causality::Output && v.name.starts_with(prefix)
            }) {
                out_vrs.push(v.vr);
                out_names.push(v.name.clone());
            }
        }
        let inst = import
            .instantiate_cs("udesmc", false, false)
            .map_err(|e| format!("fmi2Instantiate of {} failed: {e}", path.display()))?;
        Ok(ControllerFmu {
            inst: Inst::V2 {
                inst: Box::new(inst),
                import: Box::new(import),
            },
            vars,
            in_vrs,
            n_out: out_vrs.len(),
            out_vrs,
            out_names,
            terminated: false,
        })
    }

    fn open3(path: &Path) -> Result<Self, String> {
        use fmi::fmi3::Fmi3Model;
        use fmi::fmi3::schema::{Causality as C3, VariableType};
        let import = import3(path)
            .map_err(|e| format!("cannot import FMU {} (FMI 3.0): {e}", path.display()))?;
        let md = import.model_description();
        let cs = md
            .co_simulation
            .as_ref()
            .ok_or_else(|| format!("{} has no CoSimulation interface", path.display()))?;
        if cs.model_identifier != MODEL_IDENTIFIER {
            return Err(format!(
                "{} is `{}`, not the {MODEL_IDENTIFIER} controller FMU",
                path.display(),
                cs.model_identifier
            ));
        }
        let mut vars = Vec::new();
        for v in md.model_variables.iter_abstract() {
            let real = match v.data_type() {
                VariableType::FmiFloat64 => true,
                VariableType::FmiInt32 => false,
                _ => continue,
            };
            let causality = match v.causality() {
                C3::Parameter => Causality::Parameter,
                C3::CalculatedParameter => Causality::CalculatedParameter,
                C3::Input => Causality::Input,
                C3::Output => Causality::Output,
                C3::Independent => Causality::Independent,
                _ => Causality::Local,
            };
            vars.push(VarInfo {
                name: v.name().to_string(),
                vr: v.value_reference(),
                causality,
                real,
                len: 1,
                tunable: v.variability() == fmi::fmi3::schema::Variability::Tunable,
            });
        }
        // array sizes (fixed dimensions only)
        for v in md.model_variables.iter_floating() {
            let mut n = 1usize;
            for d in v.dimensions() {
                n *= d.as_fixed().ok_or_else(|| {
                    format!(
                        "{}: `{}` has a variable dimension",
                        path.display(),
                        v.name()
                    )
                })? as usize;
            }
            if let Some(info) = vars.iter_mut().find(|i| i.name == v.name()) {
                info.len = n;
            }
        }
        let find = |name: &str, c: Causality| -> Result<&VarInfo, String> {
            vars.iter()
                .find(|v| v.name == name && v.real && v.causality == c)
                .ok_or_else(|| {
                    format!(
                        "{}: no Float64 {c:?} variable `{name}` (is this a single-input single-output UdeSmcController?)",
                        path.display()
                    )
                })
        };
        let y = find("y", Causality::Input)?;
        let u_m = find("u_m", Causality::Input)?;
        if y.len != 1 || u_m.len != 1 {
            return Err(format!(
                "{}: `y` and `u_m` must be scalars (a single-input single-output controller)",
                path.display()
            ));
        }
        let in_vrs = [y.vr, u_m.vr];
        let mut out_vrs = Vec::new();
        let mut out_names = Vec::new();
        let mut n_out = 0;
        for n in OUTPUTS_FIXED {
            let v = find(n, Causality::Output)?;
            out_vrs.push(v.vr);
            out_names.push(n.to_string());
            n_out += v.len;
        }
        for n in ["x_hat", "e_hat", "sigma"] {
            if let Some(v) = vars
                .iter()
                .find(|v| v.real && v.causality == Causality::Output && v.name == n)
            {
                out_vrs.push(v.vr);
                n_out += v.len;
                if v.len == 1 && n == "sigma" {
                    out_names.push(n.to_string());
                } else {
                    out_names.extend((1..=v.len).map(|i| format!("{n}[{i}]")));
                }
            }
        }
        let inst = import
            .instantiate_cs("udesmc", false, false, false, false, &[])
            .map_err(|e| {
                format!(
                    "fmi3InstantiateCoSimulation of {} failed: {e}",
                    path.display()
                )
            })?;
        Ok(ControllerFmu {
            inst: Inst::V3 {
                inst: Box::new(inst),
                import: Box::new(import),
            },
            vars,
            in_vrs,
            out_vrs,
            n_out,
            out_names,
            terminated: false,
        })
    }

    /// The FMI major version of the loaded FMU (2 or 3).
    pub fn fmi_version(&self) -> u8 {
        match self.inst {
            Inst::V2 { .. } => 2,
            Inst::V3 { .. } => 3,
        }
    }

    /// The variables (Real and Integer) of the model description.
    pub fn variables(&self) -> &[VarInfo] {
        &self.vars
    }

    /// The names of the outputs [`Self::exchange`] returns, in order (`u`, `y_m`,
    /// `x_hat[i]`, `e_hat[j]`, `sigma`).
    pub fn output_names(&self) -> &[String] {
        &self.out_names
    }

    /// Where the FMU was extracted.
    pub fn extraction_dir(&self) -> &Path {
        match &self.inst {
            Inst::V2 { import, .. } => import.archive_path(),
            Inst::V3 { import, .. } => import.archive_path(),
        }
    }

    /// Set a parameter by name from text (Real: a float; Integer: an integer).
    /// Only `causality="parameter"` variables can be set.
    pub fn set_parameter(&mut self, name: &str, value: &str) -> Result<(), String> {
        let Some(v) = self.vars.iter().find(|v| v.name == name).cloned() else {
            let params: Vec<&str> = self
                .vars
                .iter()
                .filter(|v| v.causality == Causality::Parameter)
                .map(|v| v.name.as_str())
                .collect();
            return Err(format!(
                "the FMU has no variable `{name}`; its parameters are: {}",
                params.join(", ")
            ));
        };
        if v.causality != Causality::Parameter {
            return Err(format!(
                "`{name}` is a {:?} variable, not a parameter",
                v.causality
            ));
        }
        if v.len != 1 {
            return Err(format!(
                "--set {name}: `{name}` is an FMI 3 array of {} values; --set sets scalars",
                v.len
            ));
        }
        if v.real {
            let x: f64 = value
                .parse()
                .map_err(|_| format!("--set {name}={value}: `{value}` is not a number"))?;
            if !x.is_finite() {
                return Err(format!("--set {name}={value}: the value must be finite"));
            }
            match &mut self.inst {
                Inst::V2 { inst, .. } => strict(
                    &format!("fmi2SetReal({name} = {x})"),
                    inst.set_real(&[v.vr], &[x]),
                ),
                Inst::V3 { inst, .. } => strict3(
                    &format!("fmi3SetFloat64({name} = {x})"),
                    fmi::fmi3::GetSet::set_float64(inst.as_mut(), &[v.vr], &[x]),
                ),
            }
        } else {
            let x: i32 = value
                .parse()
                .map_err(|_| format!("--set {name}={value}: `{value}` is not an integer"))?;
            match &mut self.inst {
                Inst::V2 { inst, .. } => strict(
                    &format!("fmi2SetInteger({name} = {x})"),
                    inst.set_integer(&[v.vr], &[x]),
                ),
                Inst::V3 { inst, .. } => strict3(
                    &format!("fmi3SetInt32({name} = {x})"),
                    fmi::fmi3::GetSet::set_int32(inst.as_mut(), &[v.vr], &[x]),
                ),
            }
        }
    }

    /// Set one scalar Real (FMI 3.0: Float64) tunable parameter by value reference,
    /// during the run (`fmi2SetReal` / `fmi3SetFloat64`; the FMU leaves its state
    /// untouched when it refuses, see the top-level README, "Tuning during a run").
    /// Allocation-free on every path, so the real-time thread may call it: a refusal is
    /// a fixed text, the FMU's own reason goes to the `log` backend (and to
    /// [`capture_messages`], which the live scope's check instance,
    /// [`crate::scope::shadow::Shadow`], uses to show it).
    pub fn set_tunable(&mut self, vr: u32, x: f64) -> Result<(), &'static str> {
        match &mut self.inst {
            Inst::V2 { inst, .. } => match inst.set_real(&[vr], &[x]) {
                Ok(Fmi2Res::OK) => Ok(()),
                _ => Err("fmi2SetReal was not fmi2OK"),
            },
            Inst::V3 { inst, .. } => {
                match fmi::fmi3::GetSet::set_float64(inst.as_mut(), &[vr], &[x]) {
                    Ok(Fmi3Res::OK) => Ok(()),
                    _ => Err("fmi3SetFloat64 was not fmi3OK"),
                }
            }
        }
    }

    /// Read a Real variable by name.
    pub fn get_real_by_name(&mut self, name: &str) -> Result<f64, String> {
        let vr = self
            .vars
            .iter()
            .find(|v| v.name == name && v.real && v.len == 1)
            .map(|v| v.vr)
            .ok_or_else(|| format!("no scalar Real variable `{name}`"))?;
        let mut out = [0.0];
        match &mut self.inst {
            Inst::V2 { inst, .. } => strict(
                &format!("fmi2GetReal({name})"),
                inst.get_real(&[vr], &mut out),
            )?,
            Inst::V3 { inst, .. } => strict3(
                &format!("fmi3GetFloat64({name})"),
                fmi::fmi3::GetSet::get_float64(inst.as_mut(), &[vr], &mut out),
            )?,
        }
        Ok(out[0])
    }

    /// `fmi2SetupExperiment(start)`, `fmi2EnterInitializationMode`,
    /// `fmi2ExitInitializationMode` (the controller design runs here).
    pub fn initialize(&mut self, start_time: f64) -> Result<(), String> {
        match &mut self.inst {
            Inst::V2 { inst, .. } => {
                strict(
                    "fmi2SetupExperiment",
                    inst.setup_experiment(None, start_time, None),
                )?;
                strict(
                    "fmi2EnterInitializationMode",
                    inst.enter_initialization_mode(),
                )?;
                strict(
                    "fmi2ExitInitializationMode (the controller design)",
                    inst.exit_initialization_mode(),
                )
            }
            Inst::V3 { inst, .. } => {
                use fmi::fmi3::Common as _;
                strict3(
                    "fmi3EnterInitializationMode",
                    inst.enter_initialization_mode(None, start_time, None),
                )?;
                strict3(
                    "fmi3ExitInitializationMode (the controller design)",
                    inst.exit_initialization_mode(),
                )
            }
        }
    }

    /// One exchange at a sample instant: set `y` and `u_m`, get the outputs
    /// ([`Self::output_names`]) into `out` (`out.len() >= output_names().len()`).
    pub fn exchange(&mut self, y: f64, u_m: f64, out: &mut [f64]) -> Result<(), String> {
        let n = self.n_out;
        match &mut self.inst {
            Inst::V2 { inst, .. } => {
                strict(
                    "fmi2SetReal(y, u_m)",
                    inst.set_real(&self.in_vrs, &[y, u_m]),
                )?;
                strict(
                    "fmi2GetReal(outputs)",
                    inst.get_real(&self.out_vrs, &mut out[..n]),
                )
            }
            Inst::V3 { inst, .. } => {
                use fmi::fmi3::GetSet as _;
                strict3(
                    "fmi3SetFloat64(y, u_m)",
                    inst.set_float64(&self.in_vrs, &[y, u_m]),
                )?;
                strict3(
                    "fmi3GetFloat64(outputs)",
                    inst.get_float64(&self.out_vrs, &mut out[..n]),
                )
            }
        }
    }

    /// `fmi2DoStep(t, h, newStep = true)` / `fmi3DoStep(t, h,
    /// noSetFMUStatePriorToCurrentPoint = true)` (an FMI 3 FMU that asks for event
    /// handling or to terminate, or returns early, fails the step).
    pub fn step(&mut self, t: f64, h: f64) -> Result<(), String> {
        match &mut self.inst {
            Inst::V2 { inst, .. } => strict("fmi2DoStep", inst.do_step(t, h, true)),
            Inst::V3 { inst, .. } => {
                use fmi::fmi3::CoSimulation as _;
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
                strict3(
                    "fmi3DoStep",
                    inst.do_step(
                        t,
                        h,
                        true,
                        &mut event,
                        &mut terminate,
                        &mut early,
                        &mut last,
                    ),
                )?;
                if event || terminate || early {
                    return Err(format!(
                        "fmi3DoStep at t = {t}: eventHandlingNeeded = {event}, terminateSimulation = {terminate}, earlyReturn = {early} (the runner uses neither event mode nor early return)"
                    ));
                }
                Ok(())
            }
        }
    }

    /// `fmi2Terminate` (once).
    pub fn terminate(&mut self) -> Result<(), String> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        match &mut self.inst {
            Inst::V2 { inst, .. } => strict("fmi2Terminate", inst.terminate()),
            Inst::V3 { inst, .. } => {
                use fmi::fmi3::Common as _;
                strict3("fmi3Terminate", inst.terminate())
            }
        }
    }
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
