//! The platforms the FMUs are built for: the Rust target of each, where its binary goes
//! in an FMI 2.0 and an FMI 3.0 FMU, and the file names on each side.
//!
//! FMI 3.0 names every platform by its tuple (`x86_64-windows`, `aarch64-darwin`, ...).
//! FMI 2.0 names only the x86 ones (`win64`, `linux64`, `darwin64`); FMI 2.0.4 and 2.0.5
//! have FMI 2.0 FMUs use the FMI 3.0 tuples for any other platform, so the aarch64
//! binaries go to `aarch64-linux` and `aarch64-darwin`. The FMI 2.0 importers that look
//! only in `darwin64` on Apple silicon (fmpy, FMI Library, fmusim, fmi4c) get a
//! universal x86_64 + arm64 Mach-O there (fmu-build/README.md, "Platforms").

use std::fmt;

/// One platform an FMU binary is built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Platform {
    /// x86_64 Linux, glibc 2.17 and newer.
    X86_64Linux,
    /// aarch64 Linux, glibc 2.17 and newer.
    Aarch64Linux,
    /// x86_64 Windows 10 and newer.
    X86_64Windows,
    /// x86_64 macOS (Intel), 10.12 and newer.
    X86_64Darwin,
    /// arm64 macOS (Apple silicon), 11.0 and newer.
    Aarch64Darwin,
}

/// The kind of binary a platform loads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Os {
    /// ELF shared object (`.so`).
    Linux,
    /// PE/COFF DLL (`.dll`).
    Windows,
    /// Mach-O dylib (`.dylib`).
    Darwin,
}

impl Platform {
    /// Every platform, in the order they are built and reported.
    pub const ALL: [Platform; 5] = [
        Platform::X86_64Linux,
        Platform::Aarch64Linux,
        Platform::X86_64Windows,
        Platform::X86_64Darwin,
        Platform::Aarch64Darwin,
    ];

    /// The FMI 3.0 platform tuple, which is also the name `--platforms` takes.
    pub fn tuple(self) -> &'static str {
        match self {
            Platform::X86_64Linux => "x86_64-linux",
            Platform::Aarch64Linux => "aarch64-linux",
            Platform::X86_64Windows => "x86_64-windows",
            Platform::X86_64Darwin => "x86_64-darwin",
            Platform::Aarch64Darwin => "aarch64-darwin",
        }
    }

    /// The platform named by `tuple` (as [`Platform::tuple`] writes it).
    pub fn from_tuple(tuple: &str) -> Option<Platform> {
        Platform::ALL.into_iter().find(|p| p.tuple() == tuple)
    }

    /// The Rust target the binary is compiled for.
    pub fn rust_target(self) -> &'static str {
        match self {
            Platform::X86_64Linux => "x86_64-unknown-linux-gnu",
            Platform::Aarch64Linux => "aarch64-unknown-linux-gnu",
            Platform::X86_64Windows => "x86_64-pc-windows-gnu",
            Platform::X86_64Darwin => "x86_64-apple-darwin",
            Platform::Aarch64Darwin => "aarch64-apple-darwin",
        }
    }

    /// The operating system, which decides the binary format.
    pub fn os(self) -> Os {
        match self {
            Platform::X86_64Linux | Platform::Aarch64Linux => Os::Linux,
            Platform::X86_64Windows => Os::Windows,
            Platform::X86_64Darwin | Platform::Aarch64Darwin => Os::Darwin,
        }
    }

    /// The file name extension of the binary inside the FMU (no dot).
    pub fn extension(self) -> &'static str {
        match self.os() {
            Os::Linux => "so",
            Os::Windows => "dll",
            Os::Darwin => "dylib",
        }
    }

    /// The file name cargo gives the cdylib of `crate_name` on this platform.
    pub fn cargo_library_name(self, crate_name: &str) -> String {
        let stem = crate_name.replace('-', "_");
        match self.os() {
            Os::Linux => format!("lib{stem}.so"),
            Os::Windows => format!("{stem}.dll"),
            Os::Darwin => format!("lib{stem}.dylib"),
        }
    }

    /// The oldest OS release the binary is built for, as the README's table states it.
    pub fn minimum_os(self) -> &'static str {
        match self {
            Platform::X86_64Linux | Platform::Aarch64Linux => "glibc 2.17",
            Platform::X86_64Windows => "Windows 10",
            Platform::X86_64Darwin => "macOS 10.12",
            Platform::Aarch64Darwin => "macOS 11.0",
        }
    }

    /// `MACOSX_DEPLOYMENT_TARGET` for the macOS platforms, as `(major, minor)`.
    pub fn macos_deployment_target(self) -> Option<(u32, u32)> {
        match self {
            Platform::X86_64Darwin => Some((10, 12)),
            Platform::Aarch64Darwin => Some((11, 0)),
            _ => None,
        }
    }
}

impl fmt::Display for Platform {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.tuple())
    }
}

/// The FMI version of an FMU, which decides its folder names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0.
    Fmi2,
    /// FMI 3.0.
    Fmi3,
}

/// The FMI 2.0 folder of the universal x86_64 + arm64 macOS binary.
pub const DARWIN64: &str = "darwin64";

/// Where the binary of `platform` goes in an FMU of `version`: `binaries/<folder>`.
///
/// For FMI 2.0 the x86_64 macOS binary has no thin folder of its own: it is a slice of
/// the universal binary in [`DARWIN64`] (see [`fmi2_darwin64_slices`]).
pub fn folder(version: FmiVersion, platform: Platform) -> Option<&'static str> {
    match (version, platform) {
        (FmiVersion::Fmi3, p) => Some(p.tuple()),
        (FmiVersion::Fmi2, Platform::X86_64Linux) => Some("linux64"),
        (FmiVersion::Fmi2, Platform::X86_64Windows) => Some("win64"),
        (FmiVersion::Fmi2, Platform::X86_64Darwin) => None,
        (FmiVersion::Fmi2, p) => Some(p.tuple()),
    }
}

/// The macOS platforms among `built` whose slices make FMI 2.0's universal `darwin64`
/// binary (empty: no `darwin64`).
pub fn fmi2_darwin64_slices(built: &[Platform]) -> Vec<Platform> {
    built
        .iter()
        .copied()
        .filter(|p| p.os() == Os::Darwin)
        .collect()
}

/// Parses `--platforms`: a comma-separated list of tuples, or `all`.
pub fn parse_list(text: &str) -> Result<Vec<Platform>, String> {
    if text.trim() == "all" {
        return Ok(Platform::ALL.to_vec());
    }
    let mut out = Vec::new();
    for name in text.split(',').map(str::trim) {
        let p = Platform::from_tuple(name).ok_or_else(|| {
            let known: Vec<&str> = Platform::ALL.iter().map(|p| p.tuple()).collect();
            format!(
                "unknown platform {name:?} in --platforms (known: {}, or all)",
                known.join(", ")
            )
        })?;
        if !out.contains(&p) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuples_round_trip_and_folders_follow_the_standard() {
        for p in Platform::ALL {
            assert_eq!(Platform::from_tuple(p.tuple()), Some(p));
            assert_eq!(folder(FmiVersion::Fmi3, p), Some(p.tuple()));
        }
        assert_eq!(
            folder(FmiVersion::Fmi2, Platform::X86_64Linux),
            Some("linux64")
        );
        assert_eq!(
            folder(FmiVersion::Fmi2, Platform::X86_64Windows),
            Some("win64")
        );
        // FMI 2.0.4: platforms FMI 2.0 does not name use the FMI 3.0 tuples
        assert_eq!(
            folder(FmiVersion::Fmi2, Platform::Aarch64Linux),
            Some("aarch64-linux")
        );
        assert_eq!(
            folder(FmiVersion::Fmi2, Platform::Aarch64Darwin),
            Some("aarch64-darwin")
        );
        assert_eq!(folder(FmiVersion::Fmi2, Platform::X86_64Darwin), None);
        assert_eq!(
            fmi2_darwin64_slices(&[Platform::X86_64Linux, Platform::Aarch64Darwin]),
            vec![Platform::Aarch64Darwin]
        );
    }

    #[test]
    fn platform_lists() {
        assert_eq!(parse_list("all").unwrap(), Platform::ALL.to_vec());
        assert_eq!(
            parse_list("x86_64-windows, x86_64-linux,x86_64-windows").unwrap(),
            vec![Platform::X86_64Linux, Platform::X86_64Windows]
        );
        let e = parse_list("win64").unwrap_err();
        assert!(
            e.contains("unknown platform \"win64\"") && e.contains("x86_64-windows"),
            "{e}"
        );
        assert_eq!(
            Platform::X86_64Windows.cargo_library_name("udesmc-controller-fmi2"),
            "udesmc_controller_fmi2.dll"
        );
        assert_eq!(
            Platform::Aarch64Darwin.cargo_library_name("flexjoint-fmi3"),
            "libflexjoint_fmi3.dylib"
        );
    }
}
