//! The zig tools: [cargo-zigbuild](https://github.com/rust-cross/cargo-zigbuild) and the
//! zig toolchain of PyPI's `ziglang` package, which link the Linux libraries against
//! glibc 2.17, so that they load on every x86_64 and aarch64 Linux with glibc 2.17 or
//! newer, not only on the build machine's, and link the macOS dylibs (see
//! fmu-build/README.md; [`crate::toolchain`] builds with them).
//!
//! Both tools are installed by [`ensure_tools`], pinned, into a Python virtual
//! environment under the target directory (`<target>/fmu-build-tools/`, about 450 MB,
//! made once; `cargo clean` removes it): nothing has to be installed by hand.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cargo::Workspace;
use crate::glibc::GlibcVersion;

/// The glibc the portable FMU libraries are linked against, and the newest they may need.
pub const GLIBC_BASELINE: [u32; 2] = [2, 17];

/// The pinned PyPI packages of the tools environment.
pub const TOOL_PACKAGES: [&str; 2] = ["cargo-zigbuild==0.24.1", "ziglang==0.17.1"];

/// The Python that makes the tools environment: `$FMU_BUILD_PYTHON`, else `python3`.
pub fn python_program() -> PathBuf {
    std::env::var_os("FMU_BUILD_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("python3"))
}

/// The baseline as a [`GlibcVersion`].
pub fn baseline() -> GlibcVersion {
    GlibcVersion(GLIBC_BASELINE.to_vec())
}

/// The installed tools.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tools {
    /// The `cargo-zigbuild` executable.
    pub cargo_zigbuild: PathBuf,
    /// The environment's Python, which runs zig as `python -m ziglang`.
    pub python: PathBuf,
}

/// The tools environment of this workspace; its name changes with the pinned versions.
pub fn tools_dir(ws: &Workspace) -> PathBuf {
    let tag = TOOL_PACKAGES.join("-").replace("==", "-");
    ws.target_dir.join("fmu-build-tools").join(tag)
}

/// Name of the file written last into a complete tools environment.
const COMPLETE: &str = "fmu-build-complete";

fn tools_in(dir: &Path) -> Option<Tools> {
    let t = Tools {
        cargo_zigbuild: dir.join("bin").join("cargo-zigbuild"),
        python: dir.join("bin").join("python"),
    };
    (dir.join(COMPLETE).is_file() && t.cargo_zigbuild.is_file() && t.python.exists()).then_some(t)
}

fn run(cmd: &mut Command, what: &str) -> Result<(), String> {
    eprintln!("fmu-build: {what}: {cmd:?}");
    let status = cmd
        .status()
        .map_err(|e| format!("{what}: cannot run {:?}: {e}", cmd.get_program()))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{what} failed ({status})"))
    }
}

/// The tools, installing them first when they are not there yet (`python3 -m venv`,
/// then `pip install` of [`TOOL_PACKAGES`] from PyPI). The environment is made in a
/// temporary directory and renamed into place when complete, so an interrupted or
/// failed install leaves nothing that a later run would take for usable.
pub fn ensure_tools(ws: &Workspace) -> Result<Tools, String> {
    let dir = tools_dir(ws);
    if let Some(t) = tools_in(&dir) {
        return Ok(t);
    }
    let parent = dir.parent().expect("tools_dir has a parent");
    std::fs::create_dir_all(parent)
        .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    let tmp = parent.join(format!(".partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let result = install(&tmp).and_then(|()| {
        // a directory without the completion mark is a leftover: replace it
        if dir.exists() && tools_in(&dir).is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
        match std::fs::rename(&tmp, &dir) {
            Ok(()) => Ok(()),
            // another fmu-build finished the same install first
            Err(_) if tools_in(&dir).is_some() => Ok(()),
            Err(e) => Err(format!(
                "cannot move {} to {}: {e}",
                tmp.display(),
                dir.display()
            )),
        }
    });
    let _ = std::fs::remove_dir_all(&tmp);
    result?;
    tools_in(&dir).ok_or_else(|| format!("{} is incomplete after the install", dir.display()))
}

fn install(tmp: &Path) -> Result<(), String> {
    let python = python_program();
    eprintln!(
        "fmu-build: installing {} into {} (once)",
        TOOL_PACKAGES.join(" "),
        tmp.display()
    );
    run(
        Command::new(&python).args(["-m", "venv"]).arg(tmp),
        "making the tools environment",
    )?;
    run(
        Command::new(tmp.join("bin").join("python"))
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-input",
            ])
            .args(TOOL_PACKAGES),
        "installing cargo-zigbuild and ziglang",
    )?;
    std::fs::write(tmp.join(COMPLETE), TOOL_PACKAGES.join("\n") + "\n")
        .map_err(|e| format!("cannot write {}: {e}", tmp.join(COMPLETE).display()))
}
