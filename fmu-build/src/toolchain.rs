//! How each platform's binaries are built here, or exactly what is missing to build them.
//!
//! Two things make a platform buildable:
//!
//! - **the target's standard library**: the stable toolchain's, when rustup has the
//!   target installed (`rustup target add ...`); otherwise the nightly toolchain builds
//!   std itself (`-Zbuild-std`) from the `rust-src` component where rustup puts it,
//!   `$(rustc +nightly --print sysroot)/lib/rustlib/src/rust/library` (offline:
//!   `fmu-build/provision-toolchains`, which unpacks Debian's pinned `rust-src` there);
//! - **a linker**: zig (cargo-zigbuild, from PyPI, [`crate::portable`]) for Linux, glibc
//!   2.17, and for macOS; Debian's `x86_64-w64-mingw32-gcc` for Windows.
//!
//! One cargo invocation a platform builds all four FMU libraries, so std is built once
//! per target.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cargo::{self, Workspace};
use crate::platform::{Os, Platform};
use crate::portable::{self, Tools};

/// The command that provides everything the offline route needs on a Debian machine.
pub const PROVISION: &str = "fmu-build/provision-toolchains";

/// The nightly toolchain fmu-build uses for `-Zbuild-std`: `$FMU_BUILD_NIGHTLY`, else
/// `nightly`.
pub fn nightly_name() -> String {
    std::env::var("FMU_BUILD_NIGHTLY").unwrap_or_else(|_| "nightly".into())
}

/// Which standard library a platform is built with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Std {
    /// The stable toolchain's prebuilt std for the target.
    Stable,
    /// The nightly toolchain's cargo, building std from `rust_src`.
    BuildStd {
        /// That toolchain's cargo.
        cargo: PathBuf,
        /// That toolchain's rustc.
        rustc: PathBuf,
        /// The `library` folder of its rust-src.
        rust_src: PathBuf,
    },
}

/// Which linker a platform is built with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Linker {
    /// cargo-zigbuild and zig.
    Zig(Tools),
    /// A C compiler driver on `PATH` (mingw-w64's gcc).
    Gcc(PathBuf),
    /// This machine's own toolchain (`--native`, x86_64 Linux only).
    Native,
}

/// How a platform is built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// The platform.
    pub platform: Platform,
    /// Its std.
    pub std: Std,
    /// Its linker.
    pub linker: Linker,
}

/// A platform that cannot be built here, with what is missing and what provides it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Missing {
    /// The platform.
    pub platform: Platform,
    /// Each missing piece.
    pub what: Vec<String>,
    /// The commands that provide them.
    pub provide: Vec<String>,
}

impl std::fmt::Display for Missing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: cannot be built here: missing {}; provide it with: {}",
            self.platform,
            self.what.join(" and "),
            self.provide.join(", or ")
        )
    }
}

impl Route {
    /// One line saying how the platform is built.
    pub fn describe(&self) -> String {
        let std = match &self.std {
            Std::Stable => "the stable toolchain's std".to_string(),
            Std::BuildStd { rust_src, .. } => format!(
                "{} with -Zbuild-std (rust-src {})",
                nightly_name(),
                rust_src.display()
            ),
        };
        let linker = match &self.linker {
            Linker::Zig(_) if self.platform.os() == Os::Linux => {
                format!("cargo-zigbuild (glibc {})", portable::baseline())
            }
            Linker::Zig(_) => {
                let (a, b) = self.platform.macos_deployment_target().unwrap_or((0, 0));
                format!("cargo-zigbuild (MACOSX_DEPLOYMENT_TARGET={a}.{b})")
            }
            Linker::Gcc(p) => format!("linker {}", p.display()),
            Linker::Native => "this machine's linker and glibc (--native)".to_string(),
        };
        format!(
            "{} ({}): {std}, {linker}",
            self.platform,
            self.platform.rust_target()
        )
    }
}

/// A program on `PATH`, if there is one.
pub fn find_on_path(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|p| p.is_file())
}

fn output(cmd: &mut Command) -> Option<String> {
    let out = cmd.output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The stable rustc beside the cargo running fmu-build.
fn stable_rustc() -> PathBuf {
    let cargo = cargo::cargo_program();
    let sibling = cargo.with_file_name("rustc");
    if sibling.is_file() {
        sibling
    } else {
        PathBuf::from("rustc")
    }
}

/// Whether the stable toolchain has the prebuilt std of `target`.
pub fn stable_has_std(target: &str) -> bool {
    let Some(dir) =
        output(Command::new(stable_rustc()).args(["--print", "target-libdir", "--target", target]))
    else {
        return false;
    };
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with("libstd-") && n.ends_with(".rlib")
        })
    })
}

/// The nightly toolchain's cargo, rustc and rust-src, or what is missing of them.
pub fn nightly_build_std() -> Result<Std, String> {
    let name = nightly_name();
    let which = |tool: &str| {
        output(Command::new("rustup").args(["which", "--toolchain", &name, tool]))
            .map(PathBuf::from)
    };
    let (Some(cargo), Some(rustc)) = (which("cargo"), which("rustc")) else {
        return Err(format!(
            "the {name} toolchain (rustup toolchain list shows none)"
        ));
    };
    let sysroot = output(Command::new(&rustc).args(["--print", "sysroot"]))
        .ok_or_else(|| format!("a working {name} rustc ({})", rustc.display()))?;
    let rust_src = Path::new(&sysroot).join("lib/rustlib/src/rust/library");
    if !rust_src.join("std").join("Cargo.toml").is_file() {
        return Err(format!(
            "the rust-src component of {name} (no {})",
            rust_src.join("std").display()
        ));
    }
    Ok(Std::BuildStd {
        cargo,
        rustc,
        rust_src,
    })
}

/// How `platform` is built here, or what is missing. `native` asks for x86_64 Linux
/// with this machine's toolchain; `zig` is the result of installing the zig tools.
pub fn route(
    platform: Platform,
    native: bool,
    zig: &Result<Tools, String>,
) -> Result<Route, Missing> {
    let mut what = Vec::new();
    let mut provide = Vec::new();
    let target = platform.rust_target();
    if platform == Platform::X86_64Linux && native {
        return Ok(Route {
            platform,
            std: Std::Stable,
            linker: Linker::Native,
        });
    }
    // macOS: std itself must be compiled with hidden visibility (build()), so the
    // stable toolchain's prebuilt std does not do there
    let std = if stable_has_std(target) && platform.os() != Os::Darwin {
        Some(Std::Stable)
    } else {
        match nightly_build_std() {
            Ok(s) => Some(s),
            Err(e) if platform.os() == Os::Darwin => {
                what.push(format!(
                    "the std of {target} compiled with hidden visibility (-Zbuild-std: {e})"
                ));
                provide
                    .push("`rustup component add rust-src --toolchain nightly` (networked)".into());
                provide.push(format!(
                    "`{PROVISION}` (offline: nightly's rust-src from Debian)"
                ));
                None
            }
            Err(e) => {
                what.push(format!(
                    "the std of {target} (not installed for the stable toolchain, and for -Zbuild-std {e})"
                ));
                provide.push(format!("`rustup target add {target}` (networked)"));
                provide.push(format!(
                    "`{PROVISION}` (offline: nightly's rust-src from Debian)"
                ));
                None
            }
        }
    };
    let linker = match platform.os() {
        Os::Linux | Os::Darwin => match zig {
            Ok(t) => Some(Linker::Zig(t.clone())),
            Err(e) => {
                what.push(format!("cargo-zigbuild and zig ({e})"));
                provide.push(format!(
                    "`python3 -m venv` and pip access to PyPI ({} are installed on first use)",
                    portable::TOOL_PACKAGES.join(", ")
                ));
                None
            }
        },
        Os::Windows => match find_on_path("x86_64-w64-mingw32-gcc") {
            Some(p) => Some(Linker::Gcc(p)),
            None => {
                what.push("the linker x86_64-w64-mingw32-gcc".into());
                provide.push("`apt-get install gcc-mingw-w64-x86-64`".into());
                None
            }
        },
    };
    match (std, linker) {
        (Some(std), Some(linker)) => Ok(Route {
            platform,
            std,
            linker,
        }),
        _ => Err(Missing {
            platform,
            what,
            provide,
        }),
    }
}

/// The `CARGO_TARGET_<TRIPLE>_RUSTFLAGS` variable of `target` (flags for that target's
/// crates only, std's included under `-Zbuild-std`; build scripts are not touched).
fn rustflags_var(target: &str) -> String {
    format!(
        "CARGO_TARGET_{}_RUSTFLAGS",
        target.to_uppercase().replace('-', "_")
    )
}

/// Builds `crates` (cdylib packages) for the route's platform in one cargo invocation.
pub fn build(ws: &Workspace, route: &Route, crates: &[&str]) -> Result<(), String> {
    let target = route.platform.rust_target();
    let mut cmd = match &route.linker {
        Linker::Native => return cargo::build_release(ws, crates),
        Linker::Zig(tools) => {
            let mut c = Command::new(&tools.cargo_zigbuild);
            c.env("CARGO_ZIGBUILD_PYTHON_PATH", &tools.python);
            c.arg("zigbuild");
            let zig_target = match route.platform.os() {
                Os::Linux => format!("{target}.{}", portable::baseline()),
                _ => target.to_string(),
            };
            c.args(["--target", &zig_target]);
            if let Some((a, b)) = route.platform.macos_deployment_target() {
                c.env("MACOSX_DEPLOYMENT_TARGET", format!("{a}.{b}"));
                // zig's Mach-O linker ignores `-exported_symbols_list` (the list rustc
                // passes for a cdylib; measured with zig 0.17.1 on a C dylib too), so
                // every global symbol would be exported. Instead every Rust symbol, std's
                // included (the route builds std, see route()), is compiled with hidden
                // visibility; rustc keeps the cdylib's `#[no_mangle]` FMI functions
                // visible. binary::check_slice then holds macOS to exactly the FMI
                // functions like every other platform.
                c.env(rustflags_var(target), "-Zdefault-visibility=hidden");
                // a zig-linked dylib carries no DWARF (it stays in the objects), and the
                // nightly's rust-objcopy that rustc would run to strip it cannot start
                // here (no libLLVM): nothing to strip
                c.env("CARGO_PROFILE_RELEASE_STRIP", "none");
            }
            c
        }
        Linker::Gcc(gcc) => {
            let mut c = Command::new(match &route.std {
                Std::BuildStd { cargo, .. } => cargo.clone(),
                Std::Stable => cargo::cargo_program(),
            });
            let var = format!(
                "CARGO_TARGET_{}_LINKER",
                target.to_uppercase().replace('-', "_")
            );
            c.env(var, gcc);
            // the release profile strips debug info only; a DLL's COFF symbol table
            // (a third of its size) serves no host: its exports are in `.edata`
            c.env(rustflags_var(target), "-C link-arg=-Wl,--strip-all");
            c.args(["build", "--target", target]);
            c
        }
    };
    match &route.std {
        Std::Stable => {
            cmd.env("CARGO", cargo::cargo_program());
        }
        Std::BuildStd { cargo, rustc, .. } => {
            cmd.env("CARGO", cargo)
                .env("RUSTC", rustc)
                .arg("-Zbuild-std=std,panic_unwind");
        }
    }
    cmd.current_dir(&ws.root)
        .arg("--release")
        .arg("--manifest-path")
        .arg(ws.root.join("Cargo.toml"));
    for c in crates {
        cmd.args(["-p", c]);
    }
    eprintln!("fmu-build: {}: {cmd:?}", route.platform);
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run {:?}: {e}", cmd.get_program()))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("the {} build failed ({status})", route.platform))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_platform_names_what_and_how() {
        let m = route(
            Platform::X86_64Darwin,
            false,
            &Err("no python3 with venv".into()),
        );
        // whatever this machine has for std, zig is missing here: the error names it
        let m = m.unwrap_err();
        let text = m.to_string();
        assert!(
            text.starts_with("x86_64-darwin: cannot be built here: missing")
                && text.contains("cargo-zigbuild and zig (no python3 with venv)")
                && text.contains("PyPI"),
            "{text}"
        );
    }

    #[test]
    fn the_host_is_always_buildable_natively() {
        let r = route(Platform::X86_64Linux, true, &Err("unused".into())).unwrap();
        assert_eq!(r.linker, Linker::Native);
        assert!(stable_has_std("x86_64-unknown-linux-gnu"));
        assert!(!stable_has_std("no-such-target"));
    }
}
