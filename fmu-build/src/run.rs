//! The command-line driver: design, (build), write XML, package.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use fmi_layer::ModelDescription;

use crate::binary;
use crate::cargo::{self, Workspace};
use crate::controller;
use crate::glibc::GlibcVersion;
use crate::package::{self, Binary, FmuContents};
use crate::platform::{self, FmiVersion, Os, Platform};
use crate::toolchain::{self, Linker, Route};
use crate::{doc, lsref, plant, portable, xml};

pub use crate::cargo::source_root;
pub use crate::controller::DEFAULT_CONFIG;
pub use crate::package::Prepared;

/// The default output directory, relative to the workspace root.
pub const DEFAULT_OUT: &str = "target/fmu";

/// Builds the udesmc FMUs: UdeSmcController.fmu (the controller, from a configuration
/// file) and FlexibleJoint.fmu (the plant).
///
/// The shared libraries are built against glibc 2.17 by default (cargo-zigbuild and zig
/// from PyPI, installed on first use into `<target>/fmu-build-tools`); when they cannot be
/// installed, fmu-build builds natively and warns which glibc the FMUs then need.
///
/// A model whose design, build or packaging fails gets no new FMU (a previous one in the
/// output directory is left as it was, never deleted); the exit status is then 1.
#[derive(Debug, Parser)]
#[command(name = "fmu-build", version)]
// the field docs are the --help text, which shows `<workspace>` as written
#[allow(rustdoc::invalid_html_tags)]
pub struct Cli {
    /// The controller configuration [default: <workspace>/configs/quanser-2dsfj.toml].
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Where to write the .fmu files [default: <workspace>/target/fmu].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Build only one of the two FMUs.
    #[arg(long, value_enum)]
    pub only: Option<Only>,
    /// Do not build; package the libraries already built (the portable ones, or the
    /// native ones with `--native`).
    #[arg(long)]
    pub skip_cargo_build: bool,
    /// Build x86_64 Linux with this machine's toolchain (`cargo build --release`) instead
    /// of the portable build against glibc 2.17 (`cargo zigbuild`); the FMUs then need
    /// this machine's glibc or newer, and a warning names it.
    #[arg(long)]
    pub native: bool,
    /// The platforms to build: a comma-separated list of x86_64-linux, aarch64-linux,
    /// x86_64-windows, x86_64-darwin, aarch64-darwin, or `all`. A listed platform that
    /// cannot be built here is an error (no FMU written). Without it, every platform
    /// whose toolchain is present is built, and each other one is named with what is
    /// missing and the command that provides it.
    #[arg(long, value_name = "LIST")]
    pub platforms: Option<String>,
    /// Check every binary inside the FMUs given (format, architecture, exported
    /// functions, imported libraries, glibc, minimum macOS, code signature), print one
    /// line each and exit: non-zero if any check fails.
    #[arg(long, value_name = "FMU", num_args = 1..)]
    pub inspect: Vec<PathBuf>,
    /// Write only `<modelIdentifier>.xml` files into DIR (no build, no FMU); used to
    /// refresh the checked-in copies: `--write-model-descriptions modelDescription`.
    #[arg(long, value_name = "DIR")]
    pub write_model_descriptions: Option<PathBuf>,
    /// Rewrite the generated FMI 3.0 variable tables in FILE (the README's block between
    /// `<!-- begin fmi3-variables ... -->` and `<!-- end fmi3-variables -->`) and exit.
    #[arg(long, value_name = "FILE")]
    pub write_readme_fmi3_tables: Option<PathBuf>,
}

/// Which FMU `--only` selects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Only {
    /// UdeSmcController.fmu.
    Controller,
    /// FlexibleJoint.fmu.
    Plant,
}

const CONTROLLER_SUMMARY: &str = "The udesmc observer-based sliding-mode controller \
(uncertainty and disturbance estimator, UDE) as an FMI 2.0 Co-Simulation FMU. It was \
designed by fmu-build from the configuration shown below, which it also ships as \
resources/config.toml and reads when it is instantiated.";

const PLANT_SUMMARY: &str = "The flexible-joint plant (a motor and a link coupled by a \
torsional spring, two-mass model) as an FMI 2.0 Co-Simulation FMU, to be driven by the \
UdeSmcController FMU or any other master.";

fn check_identifier(md: &ModelDescription, expected: &str) -> Result<(), String> {
    if md.model_identifier == expected {
        Ok(())
    } else {
        Err(format!(
            "modelIdentifier is {:?}, expected {expected:?}",
            md.model_identifier
        ))
    }
}

/// Designs the controller from `config_path`, printing the design report to stdout.
pub fn prepare_controller(config_path: &Path, shown_name: &str) -> Result<Prepared, String> {
    // `extends` resolved: the FMU's resources/config.toml needs no other file
    let text = udesmc::config::Config::resolve_file(config_path)
        .map_err(|e| format!("invalid controller configuration: {e}"))?;
    let designed = controller::design(&text).map_err(|e| format!("{shown_name}: {e}"))?;
    println!(
        "== {} design report ({shown_name}) ==\n{}",
        controller::MODEL_IDENTIFIER,
        designed.report.trim_end()
    );
    let md = designed.description;
    check_identifier(&md, controller::MODEL_IDENTIFIER)?;
    let xml = xml::model_description_xml(&md)?;
    let documentation_html = doc::index_html(
        &md,
        CONTROLLER_SUMMARY,
        Some(&designed.report),
        Some((shown_name, &text)),
    );
    // the reference results were made with the default configuration: only its FMU gets them
    let default_text = fs::read_to_string(source_root().join(DEFAULT_CONFIG)).ok();
    let extra_files =
        lsref::for_model(&source_root(), &md, default_text.as_deref() == Some(&text))?
            .unwrap_or_default();
    let documentation_html = if extra_files.is_empty() {
        documentation_html
    } else {
        lsref::link_from_index(&documentation_html)
    };
    Ok(Prepared {
        description: md,
        xml,
        crate_name: controller::CRATE,
        resources: vec![("config.toml".into(), text.into_bytes())],
        documentation_html,
        extra_files,
        fmi3: false,
    })
}

/// Builds the plant's description and documentation.
pub fn prepare_plant() -> Result<Prepared, String> {
    let md = plant::description()?;
    check_identifier(&md, plant::MODEL_IDENTIFIER)?;
    let xml = xml::model_description_xml(&md)?;
    let documentation_html = doc::index_html(&md, PLANT_SUMMARY, None, None);
    let extra_files = lsref::for_model(&source_root(), &md, true)?.unwrap_or_default();
    let documentation_html = if extra_files.is_empty() {
        documentation_html
    } else {
        lsref::link_from_index(&documentation_html)
    };
    Ok(Prepared {
        description: md,
        xml,
        crate_name: plant::CRATE,
        resources: vec![],
        documentation_html,
        extra_files,
        fmi3: false,
    })
}

/// The FMI 3.0 counterparts of the FMUs `cli` selects; a model whose FMI 3.0 preparation
/// fails is left out, with the error printed (and `true` returned with the others).
fn prepare_fmi3(cli: &Cli, ws: &Workspace) -> (Vec<Prepared>, bool) {
    let mut out = Vec::new();
    let mut failed = false;
    let mut keep = |id: &str, p: Result<Prepared, String>| match p {
        Ok(p) => out.push(p),
        Err(e) => {
            eprintln!("error: {id} (FMI 3.0): {e}\nerror: no fmi3/{id}.fmu written");
            failed = true;
        }
    };
    if cli.only != Some(Only::Plant) {
        let config = cli
            .config
            .clone()
            .unwrap_or_else(|| ws.root.join(DEFAULT_CONFIG));
        let shown = display_relative(&config, &ws.root);
        keep(
            controller::MODEL_IDENTIFIER,
            crate::fmi3::prepare_controller(&config, &shown),
        );
    }
    if cli.only != Some(Only::Controller) {
        keep(plant::MODEL_IDENTIFIER, crate::fmi3::prepare_plant());
    }
    (out, failed)
}

/// Writes `text` to `path` through a temporary file and a rename.
pub fn write_atomically(path: &Path, text: &str) -> Result<(), String> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let tmp = dir.join(format!(
        ".{}.partial-{}",
        path.file_name().unwrap_or_default().to_string_lossy(),
        std::process::id()
    ));
    let result = fs::write(&tmp, text).and_then(|()| fs::rename(&tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn display_relative(path: &Path, base: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Rewrites the FMI 3.0 variable tables of `path` ([`crate::fmi3::readme_block`]).
fn write_readme_tables(path: &Path) -> Result<(), String> {
    let text =
        fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let new = crate::fmi3::replace_block(&text, &crate::fmi3::readme_block()?)?;
    write_atomically(path, &new)
}

/// Runs the whole command; errors are printed to stderr.
pub fn run(cli: &Cli) -> ExitCode {
    if let Some(path) = &cli.write_readme_fmi3_tables {
        return match write_readme_tables(path) {
            Ok(()) => {
                println!("wrote the FMI 3.0 variable tables into {}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    if !cli.inspect.is_empty() {
        return match inspect_fmus(&cli.inspect) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let ws = match cargo::locate(&cargo::default_manifest()) {
        Ok(ws) => ws,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut failed = false;
    let mut ready: Vec<Prepared> = Vec::new();

    if cli.only != Some(Only::Plant) {
        let config = cli
            .config
            .clone()
            .unwrap_or_else(|| ws.root.join(DEFAULT_CONFIG));
        let shown = display_relative(&config, &ws.root);
        match prepare_controller(&config, &shown) {
            Ok(p) => ready.push(p),
            Err(e) => {
                eprintln!(
                    "error: {}: {e}\nerror: no {}.fmu written",
                    controller::MODEL_IDENTIFIER,
                    controller::MODEL_IDENTIFIER
                );
                failed = true;
            }
        }
    }
    if cli.only != Some(Only::Controller) {
        match prepare_plant() {
            Ok(p) => ready.push(p),
            Err(e) => {
                eprintln!(
                    "error: {}: {e}\nerror: no {}.fmu written",
                    plant::MODEL_IDENTIFIER,
                    plant::MODEL_IDENTIFIER
                );
                failed = true;
            }
        }
    }

    // the FMI 3.0 FMUs of the same models (crate::fmi3), written to <out>/fmi3/
    let (fmi3_ready, fmi3_failed) = prepare_fmi3(cli, &ws);
    failed |= fmi3_failed;
    ready.extend(fmi3_ready);

    if let Some(dir) = &cli.write_model_descriptions {
        for p in &ready {
            let dir = if p.fmi3 {
                dir.join(crate::fmi3::SUBDIR)
            } else {
                dir.clone()
            };
            let path = dir.join(format!("{}.xml", p.description.model_identifier));
            match write_atomically(&path, &p.xml) {
                Ok(()) => println!("wrote {}", path.display()),
                Err(e) => {
                    eprintln!("error: {e}");
                    failed = true;
                }
            }
        }
        return exit(failed);
    }

    let (wanted, strict) = match &cli.platforms {
        Some(list) => match platform::parse_list(list) {
            Ok(p) => (p, true),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => (Platform::ALL.to_vec(), false),
    };
    let crates: Vec<&str> = ready.iter().map(|p| p.crate_name).collect();
    let built = if cli.skip_cargo_build {
        already_built(&ws, &wanted, strict, cli.native, &crates)
    } else {
        choose_routes(&ws, &wanted, strict, cli.native).and_then(|routes| {
            for route in &routes {
                if !crates.is_empty() {
                    toolchain::build(&ws, route, &crates)?;
                }
            }
            Ok(routes
                .iter()
                .map(|r| Built {
                    platform: r.platform,
                    native: r.linker == Linker::Native,
                })
                .collect())
        })
    };
    let built = match built {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}\nerror: no FMU written");
            return ExitCode::FAILURE;
        }
    };

    let out = cli.out.clone().unwrap_or_else(|| ws.root.join(DEFAULT_OUT));
    for p in ready {
        if let Err(e) = package_one(&ws, &out, p, &built) {
            eprintln!("error: {e}");
            failed = true;
        }
    }
    let names: Vec<&str> = built.iter().map(|b| b.platform.tuple()).collect();
    println!("fmu-build: platforms packaged: {}", names.join(", "));
    exit(failed)
}

/// A platform whose libraries are built, and whether natively (`--native`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Built {
    /// The platform.
    pub platform: Platform,
    /// Built by `cargo build --release` for this machine (x86_64 Linux, `--native`).
    pub native: bool,
}

impl Built {
    /// Where cargo put its release libraries.
    fn dir(&self, ws: &Workspace) -> PathBuf {
        if self.native {
            ws.target_dir.join("release")
        } else {
            ws.target_dir
                .join(self.platform.rust_target())
                .join("release")
        }
    }

    fn library(&self, ws: &Workspace, crate_name: &str) -> PathBuf {
        self.dir(ws)
            .join(self.platform.cargo_library_name(crate_name))
    }
}

/// `--skip-cargo-build`: the wanted platforms whose libraries are there. A platform
/// asked for by name (`strict`) whose libraries are missing is an error; without
/// `--platforms`, the platforms found are packaged and the others named.
fn already_built(
    ws: &Workspace,
    wanted: &[Platform],
    strict: bool,
    native: bool,
    crates: &[&str],
) -> Result<Vec<Built>, String> {
    let mut out = Vec::new();
    let mut absent = Vec::new();
    for &platform in wanted {
        let b = Built {
            platform,
            native: native && platform == Platform::X86_64Linux,
        };
        match crates
            .iter()
            .map(|c| b.library(ws, c))
            .find(|p| !p.is_file())
        {
            None => out.push(b),
            Some(path) => absent.push(format!(
                "{}: {} not found (build it without --skip-cargo-build)",
                platform,
                path.display()
            )),
        }
    }
    if strict && !absent.is_empty() || out.is_empty() {
        return Err(absent.join("\n"));
    }
    for a in &absent {
        eprintln!("warning: {a}; the FMUs will have no binary for it");
    }
    Ok(out)
}

/// The route of each wanted platform. A platform that cannot be built is an error when
/// `strict` (it was asked for by name), else a warning naming what is missing; x86_64
/// Linux then falls back to the native build, as it always has.
fn choose_routes(
    ws: &Workspace,
    wanted: &[Platform],
    strict: bool,
    native: bool,
) -> Result<Vec<Route>, String> {
    let needs_zig = wanted
        .iter()
        .any(|&p| p.os() != Os::Windows && !(p == Platform::X86_64Linux && native));
    let zig = if needs_zig {
        portable::ensure_tools(ws)
    } else {
        Err("not needed".into())
    };
    let mut routes = Vec::new();
    let mut missing = Vec::new();
    for &p in wanted {
        match toolchain::route(p, native, &zig) {
            Ok(r) => routes.push(r),
            Err(m) if strict => return Err(m.to_string()),
            Err(m) if p == Platform::X86_64Linux => {
                eprintln!(
                    "warning: the portable build (glibc {}) is not possible here: {m}\n\
                     warning: building natively instead; these FMUs will need this machine's \
                     glibc or newer (named below), not glibc {}",
                    portable::baseline(),
                    portable::baseline()
                );
                routes.push(toolchain::route(p, true, &zig).map_err(|m| m.to_string())?);
            }
            Err(m) => missing.push(m),
        }
    }
    for r in &routes {
        eprintln!("fmu-build: building {}", r.describe());
    }
    for m in &missing {
        eprintln!(
            "warning: {m}\nwarning: the FMUs will have no {} binary",
            m.platform
        );
    }
    if routes.is_empty() {
        return Err("no platform can be built here".into());
    }
    Ok(routes)
}

/// Reads and checks the library of `crate_name` built for `built`; returns its bytes.
fn checked_library(
    ws: &Workspace,
    crate_name: &str,
    built: &Built,
    version: FmiVersion,
) -> Result<Vec<u8>, String> {
    let path = built.library(ws, crate_name);
    let bytes = std::fs::read(&path).map_err(|e| {
        format!(
            "cannot read {} ({e}; build it without --skip-cargo-build)",
            path.display()
        )
    })?;
    let mut slices = binary::inspect(&bytes, &[built.platform])
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let slice = &mut slices[0];
    if built.native {
        // the glibc baseline is for the portable build (binary::check_slice): a native
        // one is packaged with a warning naming the glibc it needs
        eprintln!("{}", native_glibc_warning(&path, slice.glibc.as_ref()));
        slice.glibc = None;
    }
    binary::check_slice(slice, version).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!("fmu-build: {}: {}", path.display(), binary::describe(slice));
    Ok(bytes)
}

/// The binaries of one FMU: one a platform folder, and for FMI 2.0 the universal
/// `darwin64` binary of the macOS slices.
fn binaries(ws: &Workspace, p: &Prepared, built: &[Built]) -> Result<Vec<Binary>, String> {
    let version = if p.fmi3 {
        FmiVersion::Fmi3
    } else {
        FmiVersion::Fmi2
    };
    let mut out = Vec::new();
    let mut darwin = Vec::new();
    for b in built {
        let bytes = checked_library(ws, p.crate_name, b, version)?;
        if version == FmiVersion::Fmi2 && b.platform.os() == Os::Darwin {
            darwin.push((b.platform, bytes.clone()));
        }
        if let Some(folder) = platform::folder(version, b.platform) {
            out.push(Binary {
                folder: folder.to_string(),
                extension: b.platform.extension(),
                bytes,
            });
        }
    }
    if !darwin.is_empty() {
        let slices: Vec<Platform> = darwin.iter().map(|(p, _)| *p).collect();
        let fat = crate::universal::join(darwin.into_iter().map(|(_, b)| b).collect())?;
        for s in binary::inspect(&fat, &slices)? {
            binary::check_slice(&s, version)?;
        }
        eprintln!(
            "fmu-build: {}/{}: universal {}",
            platform::DARWIN64,
            p.description.model_identifier,
            slices
                .iter()
                .map(|p| p.tuple())
                .collect::<Vec<_>>()
                .join(" + ")
        );
        out.push(Binary {
            folder: platform::DARWIN64.to_string(),
            extension: "dylib",
            bytes: fat,
        });
    }
    Ok(out)
}

/// Checks every binary inside each FMU of `paths` ([`binary`]); prints one line each.
pub fn inspect_fmus(paths: &[PathBuf]) -> Result<(), String> {
    let mut problems = Vec::new();
    for path in paths {
        for (name, report) in crate::inspect::fmu(path)? {
            match report {
                Ok(lines) => {
                    for l in lines {
                        println!("{}: {name}: {l}", path.display());
                    }
                }
                Err(e) => {
                    println!("{}: {name}: FAILED: {e}", path.display());
                    problems.push(format!("{}: {name}: {e}", path.display()));
                }
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!("{} binaries failed their checks", problems.len()))
    }
}

/// The warning for a native build of `library`, which needs glibc `needs`.
pub fn native_glibc_warning(library: &Path, needs: Option<&GlibcVersion>) -> String {
    let shown = needs.map_or("none".to_string(), GlibcVersion::to_string);
    format!(
        "warning: {} is a native build: it needs glibc {shown} or newer and will not load \
         on Linux systems with an older glibc (build without --native for the glibc {} baseline)",
        library.display(),
        portable::baseline()
    )
}

fn package_one(ws: &Workspace, out: &Path, p: Prepared, built: &[Built]) -> Result<(), String> {
    let id = if p.fmi3 {
        format!("{}/{}", crate::fmi3::SUBDIR, p.description.model_identifier)
    } else {
        p.description.model_identifier.clone()
    };
    let binaries =
        binaries(ws, &p, built).map_err(|e| format!("{id}: {e}; no {id}.fmu written"))?;
    let out = if p.fmi3 {
        out.join(crate::fmi3::SUBDIR)
    } else {
        out.to_path_buf()
    };
    let path = package::write_fmu(
        &out,
        &FmuContents {
            model_identifier: p.description.model_identifier.clone(),
            model_description_xml: p.xml,
            binaries,
            resources: p.resources,
            documentation_html: p.documentation_html,
            extra_files: p.extra_files,
        },
    )
    .map_err(|e| format!("{id}: {e}; no {id}.fmu written"))?;
    println!("wrote {}", path.display());
    Ok(())
}

fn exit(failed: bool) -> ExitCode {
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_native_build_is_packaged_with_a_warning_naming_its_glibc() {
        let v = GlibcVersion::from_version_name("GLIBC_2.35").unwrap();
        let w = native_glibc_warning(Path::new("/t/libx.so"), Some(&v));
        assert!(
            w.starts_with("warning:") && w.contains("needs glibc 2.35 or newer"),
            "{w}"
        );
    }
}
