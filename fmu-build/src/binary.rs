//! The checks every FMU binary gets before it is packaged, whatever its platform:
//!
//! - it is the right format and architecture (ELF x86_64 / aarch64, PE x86_64, Mach-O
//!   x86_64 / arm64, a universal Mach-O holding exactly the slices asked for);
//! - it exports exactly the functions of its FMI version, no more, no fewer;
//! - Linux: it needs glibc 2.17 at most ([`crate::glibc`]);
//! - Windows: it imports only DLLs that every Windows 10 and 11 has (no `libgcc_s`,
//!   no `libwinpthread`, no MSVC runtime to ship);
//! - macOS: it links only `libSystem`, declares its minimum macOS (at most 11.0 for
//!   arm64, 10.12 for x86_64), and an arm64 slice carries a code signature (Apple
//!   silicon refuses to load unsigned code; the linker's ad-hoc signature is enough).
//!
//! [`inspect`] returns what was found as one line a slice, for fmu-build's report and
//! `fmu-build --inspect FMU...`.

use std::collections::BTreeSet;

use object::macho;
use object::read::macho::{FatArch, MachHeader, MachOFatFile32};
use object::{Architecture, BinaryFormat, Object};

use crate::glibc::{self, GlibcVersion};
use crate::platform::{FmiVersion, Os, Platform};
use crate::portable;

/// Every function an FMI 2.0 Co-Simulation binary exports (FMI 2.0.4, `fmi2Functions.h`).
pub const FMI2_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// Every function of `fmi3Functions.h` (FMI 3.0.2): an FMI 3.0 binary exports them all,
/// also those of interfaces it does not offer (they return `fmi3Error`).
pub const FMI3_FUNCTIONS: [&str; 75] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];

/// The DLLs a Windows FMU binary may import: part of every Windows 10 and 11.
/// (Rust's std imports `bcryptprimitives.dll` for `ProcessPrng`, Windows 10 and later,
/// and the `api-ms-win-core-synch` API set for `WaitOnAddress`.)
pub const WINDOWS_SYSTEM_DLLS: [&str; 9] = [
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "ws2_32.dll",
    "userenv.dll",
    "advapi32.dll",
    "bcrypt.dll",
    "bcryptprimitives.dll",
    "api-ms-win-core-synch-l1-2-0.dll",
];

/// The symbols every macOS dylib zig links exports besides the FMI functions (leading
/// `_` removed): the two its Mach-O linker defines (the image's header,
/// `__mh_dylib_header`, and `___dso_handle`), and the two OS-version queries of zig's
/// compiler-rt, which it links into every image (`___isOSVersionAtLeast`,
/// `___isPlatformVersionAtLeast`, what `@available` / `__builtin_available` call). Not
/// code of the FMU, and harmless under macOS's two-level namespace; anything else is
/// refused.
pub const MACOS_LINKER_SYMBOLS: [&str; 4] = [
    "_mh_dylib_header",
    "__dso_handle",
    "__isOSVersionAtLeast",
    "__isPlatformVersionAtLeast",
];

/// The one library a macOS binary may link.
pub const MACOS_LIBSYSTEM: &str = "/usr/lib/libSystem.B.dylib";

/// The functions a binary of `version` exports, as a set.
pub fn fmi_functions(version: FmiVersion) -> BTreeSet<&'static str> {
    match version {
        FmiVersion::Fmi2 => FMI2_FUNCTIONS.into_iter().collect(),
        FmiVersion::Fmi3 => FMI3_FUNCTIONS.into_iter().collect(),
    }
}

/// What one slice of a binary is, as found in it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slice {
    /// The platform the slice is for.
    pub platform: Platform,
    /// The exported function names (Mach-O's leading `_` removed).
    pub exports: BTreeSet<String>,
    /// The shared libraries it loads (ELF `DT_NEEDED`, PE imports, Mach-O `LC_LOAD_DYLIB`).
    pub libraries: Vec<String>,
    /// Linux: the newest glibc symbol version it needs.
    pub glibc: Option<GlibcVersion>,
    /// macOS: the minimum OS version it declares, as `(major, minor)`.
    pub macos_min: Option<(u32, u32)>,
    /// macOS: whether it carries `LC_CODE_SIGNATURE`.
    pub signed: bool,
}

/// Reads the slices of `data`, which `expected` says it holds: one platform for a thin
/// binary, the macOS platforms of a universal one (in any order).
pub fn inspect(data: &[u8], expected: &[Platform]) -> Result<Vec<Slice>, String> {
    let universal = expected.len() > 1;
    if universal {
        if expected.iter().any(|p| p.os() != Os::Darwin) {
            return Err("only macOS binaries can be universal".into());
        }
        let fat = MachOFatFile32::parse(data)
            .map_err(|e| format!("not a universal (fat) Mach-O file: {e}"))?;
        let mut out = Vec::new();
        for arch in fat.arches() {
            let (offset, size) = arch.file_range();
            let bytes = usize::try_from(offset)
                .ok()
                .zip(usize::try_from(offset + size).ok())
                .and_then(|(a, b)| data.get(a..b))
                .ok_or("a slice of the universal binary lies outside the file")?;
            out.push(inspect_thin(bytes)?);
        }
        let mut found: Vec<Platform> = out.iter().map(|s| s.platform).collect();
        let mut want = expected.to_vec();
        found.sort();
        want.sort();
        if found != want {
            return Err(format!(
                "the universal binary holds {}, expected {}",
                names(&found),
                names(&want)
            ));
        }
        Ok(out)
    } else {
        let s = inspect_thin(data)?;
        match expected.first() {
            Some(&p) if p == s.platform => Ok(vec![s]),
            Some(p) => Err(format!("the binary is for {}, expected {p}", s.platform)),
            None => Err("no platform expected".into()),
        }
    }
}

fn names(ps: &[Platform]) -> String {
    ps.iter().map(|p| p.tuple()).collect::<Vec<_>>().join(" + ")
}

fn inspect_thin(data: &[u8]) -> Result<Slice, String> {
    let file = object::File::parse(data).map_err(|e| format!("not a known binary: {e}"))?;
    let platform = match (file.format(), file.architecture()) {
        (BinaryFormat::Elf, Architecture::X86_64) => Platform::X86_64Linux,
        (BinaryFormat::Elf, Architecture::Aarch64) => Platform::Aarch64Linux,
        (BinaryFormat::Pe, Architecture::X86_64) => Platform::X86_64Windows,
        (BinaryFormat::MachO, Architecture::X86_64) => Platform::X86_64Darwin,
        (BinaryFormat::MachO, Architecture::Aarch64) => Platform::Aarch64Darwin,
        (f, a) => return Err(format!("unexpected binary: {f:?} for {a:?}")),
    };
    let strip = |n: &[u8]| {
        let n = String::from_utf8_lossy(n).into_owned();
        match platform.os() {
            Os::Darwin => n.strip_prefix('_').map(str::to_string).unwrap_or(n),
            _ => n,
        }
    };
    let mut exports = BTreeSet::new();
    for e in file
        .exports()
        .map_err(|e| format!("cannot read the exports: {e}"))?
    {
        let e = e.map_err(|e| format!("cannot read an export: {e}"))?;
        match e.name().name() {
            Some(n) => exports.insert(strip(n)),
            None => exports.insert(format!("{:?}", e.name())),
        };
    }
    let mut slice = Slice {
        platform,
        exports,
        libraries: Vec::new(),
        glibc: None,
        macos_min: None,
        signed: false,
    };
    match platform.os() {
        Os::Linux => {
            slice.glibc = glibc::required_versions(data)?.into_iter().next_back();
            slice.libraries = elf_needed(&file)?;
        }
        Os::Windows => {
            let mut libs = BTreeSet::new();
            for i in file
                .imports()
                .map_err(|e| format!("cannot read the imports: {e}"))?
            {
                let i = i.map_err(|e| format!("cannot read an import: {e}"))?;
                libs.insert(String::from_utf8_lossy(i.library()).to_ascii_lowercase());
            }
            slice.libraries = libs.into_iter().collect();
        }
        Os::Darwin => macho_commands(data, &mut slice)?,
    }
    Ok(slice)
}

fn elf_needed(file: &object::File<'_>) -> Result<Vec<String>, String> {
    // the libraries named by DT_NEEDED, through the symbol imports' library names is not
    // available for ELF; read the dynamic section instead
    let object::File::Elf64(elf) = file else {
        return Err("not a 64-bit ELF file".into());
    };
    use object::read::elf::{Dyn, SectionHeader};
    let endian = elf.endian();
    let data = elf.data();
    let sections = elf.elf_section_table();
    let mut out = Vec::new();
    for section in sections.iter() {
        let Some((entries, link)) = section
            .dynamic(endian, data)
            .map_err(|e| format!("bad .dynamic: {e}"))?
        else {
            continue;
        };
        let strings = sections
            .strings(endian, data, link)
            .map_err(|e| format!("bad .dynstr: {e}"))?;
        for d in entries {
            if d.tag(endian) == object::elf::DT_NEEDED {
                let name = d
                    .string(endian, strings)
                    .map_err(|e| format!("bad DT_NEEDED: {e}"))?;
                out.push(String::from_utf8_lossy(name).into_owned());
            }
        }
    }
    Ok(out)
}

fn macho_commands(data: &[u8], slice: &mut Slice) -> Result<(), String> {
    let header = macho::MachHeader64::<object::Endianness>::parse(data, 0)
        .map_err(|e| format!("bad Mach-O header: {e}"))?;
    let endian = header
        .endian()
        .map_err(|e| format!("bad Mach-O header: {e}"))?;
    let mut commands = header
        .load_commands(endian, data, 0)
        .map_err(|e| format!("bad Mach-O load commands: {e}"))?;
    let version = |v: macho::Version| (u32::from(v.major()), u32::from(v.minor()));
    while let Some(c) = commands
        .next()
        .map_err(|e| format!("bad Mach-O load command: {e}"))?
    {
        match c.cmd() {
            macho::LC_CODE_SIGNATURE => slice.signed = true,
            macho::LC_BUILD_VERSION => {
                if let Some((b, _)) = c
                    .build_version(endian)
                    .map_err(|e| format!("bad LC_BUILD_VERSION: {e}"))?
                {
                    slice.macos_min = Some(version(b.minos.get(endian)));
                }
            }
            macho::LC_VERSION_MIN_MACOSX => {
                let v: &macho::VersionMinCommand<object::Endianness> = c
                    .data()
                    .map_err(|e| format!("bad LC_VERSION_MIN_MACOSX: {e}"))?;
                slice.macos_min = Some(version(v.version.get(endian)));
            }
            _ => {
                if let Some(d) = c.dylib().map_err(|e| format!("bad dylib command: {e}"))? {
                    let name = c
                        .string(endian, d.dylib.name)
                        .map_err(|e| format!("bad dylib name: {e}"))?;
                    slice
                        .libraries
                        .push(String::from_utf8_lossy(name).into_owned());
                }
            }
        }
    }
    Ok(())
}

/// Checks one slice against the rules of its platform (module docs); the error names
/// every rule it breaks.
pub fn check_slice(slice: &Slice, version: FmiVersion) -> Result<(), String> {
    let mut problems = Vec::new();
    let want = fmi_functions(version);
    let missing: Vec<&str> = want
        .iter()
        .copied()
        .filter(|f| !slice.exports.contains(*f))
        .collect();
    let extra: Vec<&str> = slice
        .exports
        .iter()
        .map(String::as_str)
        .filter(|f| !want.contains(f))
        .filter(|f| !(slice.platform.os() == Os::Darwin && MACOS_LINKER_SYMBOLS.contains(f)))
        .collect();
    if !missing.is_empty() {
        problems.push(format!("does not export {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        problems.push(format!(
            "exports more than the FMI functions: {}",
            extra.join(", ")
        ));
    }
    match slice.platform.os() {
        Os::Linux => {
            let baseline = portable::baseline();
            if let Some(v) = &slice.glibc
                && *v > baseline
            {
                problems.push(format!(
                    "needs glibc {v}, newer than the {baseline} baseline"
                ));
            }
        }
        Os::Windows => {
            let foreign: Vec<&str> = slice
                .libraries
                .iter()
                .map(String::as_str)
                .filter(|l| !WINDOWS_SYSTEM_DLLS.contains(l))
                .collect();
            if !foreign.is_empty() {
                problems.push(format!(
                    "imports DLLs that are not part of Windows: {}",
                    foreign.join(", ")
                ));
            }
        }
        Os::Darwin => {
            let foreign: Vec<&str> = slice
                .libraries
                .iter()
                .map(String::as_str)
                .filter(|l| *l != MACOS_LIBSYSTEM)
                .collect();
            if !foreign.is_empty() {
                problems.push(format!("links more than libSystem: {}", foreign.join(", ")));
            }
            let limit = slice
                .platform
                .macos_deployment_target()
                .expect("a macOS platform");
            match slice.macos_min {
                None => problems.push("declares no minimum macOS version".into()),
                Some(v) if v > limit => problems.push(format!(
                    "needs macOS {}.{}, newer than {}.{}",
                    v.0, v.1, limit.0, limit.1
                )),
                Some(_) => {}
            }
            if slice.platform == Platform::Aarch64Darwin && !slice.signed {
                problems.push("arm64 slice has no code signature (LC_CODE_SIGNATURE)".into());
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!("{}: {}", slice.platform, problems.join("; ")))
    }
}

/// The report line of a slice that passed [`check_slice`].
pub fn describe(slice: &Slice) -> String {
    let what = match slice.platform.os() {
        Os::Linux => format!(
            "glibc {}",
            slice
                .glibc
                .as_ref()
                .map_or("none".to_string(), GlibcVersion::to_string)
        ),
        Os::Windows => format!("imports {}", slice.libraries.join(" ")),
        Os::Darwin => {
            let (a, b) = slice.macos_min.unwrap_or((0, 0));
            format!(
                "macOS {a}.{b}+, {}, links {}",
                if slice.signed { "signed" } else { "unsigned" },
                slice.libraries.join(" ")
            )
        }
    };
    let fmi = slice
        .exports
        .iter()
        .filter(|e| e.starts_with("fmi2") || e.starts_with("fmi3"))
        .count();
    format!("{}: {fmi} FMI functions exported, {what}", slice.platform)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(platform: Platform, exports: &[&str]) -> Slice {
        Slice {
            platform,
            exports: exports.iter().map(|s| s.to_string()).collect(),
            libraries: Vec::new(),
            glibc: None,
            macos_min: platform.macos_deployment_target(),
            signed: true,
        }
    }

    #[test]
    fn the_function_lists_have_no_repeats() {
        assert_eq!(fmi_functions(FmiVersion::Fmi2).len(), FMI2_FUNCTIONS.len());
        assert_eq!(fmi_functions(FmiVersion::Fmi3).len(), FMI3_FUNCTIONS.len());
    }

    #[test]
    fn exports_must_be_exactly_the_fmi_functions() {
        let all: Vec<&str> = FMI2_FUNCTIONS.to_vec();
        assert!(check_slice(&slice(Platform::X86_64Windows, &all), FmiVersion::Fmi2).is_ok());
        let e =
            check_slice(&slice(Platform::X86_64Windows, &all[1..]), FmiVersion::Fmi2).unwrap_err();
        assert!(e.contains("does not export fmi2GetTypesPlatform"), "{e}");
        let mut more = all.clone();
        more.push("rust_eh_personality");
        let e = check_slice(&slice(Platform::X86_64Windows, &more), FmiVersion::Fmi2).unwrap_err();
        assert!(
            e.contains("exports more than the FMI functions: rust_eh_personality"),
            "{e}"
        );
        // the FMI 2.0 set is not an FMI 3.0 binary
        assert!(check_slice(&slice(Platform::X86_64Windows, &all), FmiVersion::Fmi3).is_err());
    }

    #[test]
    fn macos_exports_are_the_fmi_functions_and_the_linkers_four() {
        let mut all: Vec<&str> = FMI3_FUNCTIONS.to_vec();
        all.extend(MACOS_LINKER_SYMBOLS);
        let mut m = slice(Platform::Aarch64Darwin, &all);
        m.libraries = vec![MACOS_LIBSYSTEM.into()];
        assert!(check_slice(&m, FmiVersion::Fmi3).is_ok());
        assert!(describe(&m).contains("75 FMI functions exported, macOS 11.0+"));
        // one Rust symbol more is refused, as on every platform
        m.exports.insert("_RNvCs_3std2io5error".into());
        let e = check_slice(&m, FmiVersion::Fmi3).unwrap_err();
        assert!(
            e.contains("exports more than the FMI functions: _RNvCs_3std2io5error"),
            "{e}"
        );
        // the linker's symbols are allowed on macOS only
        let mut w: Vec<&str> = FMI3_FUNCTIONS.to_vec();
        w.push("__dso_handle");
        assert!(check_slice(&slice(Platform::X86_64Linux, &w), FmiVersion::Fmi3).is_err());
        // a missing FMI function is refused on macOS too
        let m = slice(Platform::Aarch64Darwin, &FMI3_FUNCTIONS[1..]);
        assert!(check_slice(&m, FmiVersion::Fmi3).is_err());
    }

    #[test]
    fn platform_rules() {
        let all: Vec<&str> = FMI3_FUNCTIONS.to_vec();
        let mut w = slice(Platform::X86_64Windows, &all);
        w.libraries = vec!["kernel32.dll".into(), "libgcc_s_seh-1.dll".into()];
        let e = check_slice(&w, FmiVersion::Fmi3).unwrap_err();
        assert!(e.contains("not part of Windows: libgcc_s_seh-1.dll"), "{e}");

        let mut m = slice(Platform::Aarch64Darwin, &all);
        m.libraries = vec![MACOS_LIBSYSTEM.into()];
        assert!(check_slice(&m, FmiVersion::Fmi3).is_ok());
        m.signed = false;
        m.macos_min = Some((15, 0));
        let e = check_slice(&m, FmiVersion::Fmi3).unwrap_err();
        assert!(
            e.contains("no code signature") && e.contains("needs macOS 15.0"),
            "{e}"
        );
        // x86_64 slices need no signature, but 10.12 at most
        let mut x = slice(Platform::X86_64Darwin, &all);
        x.signed = false;
        assert!(check_slice(&x, FmiVersion::Fmi3).is_ok());
        x.macos_min = Some((10, 13));
        assert!(check_slice(&x, FmiVersion::Fmi3).is_err());

        let mut l = slice(Platform::Aarch64Linux, &all);
        l.glibc = GlibcVersion::from_version_name("GLIBC_2.34");
        let e = check_slice(&l, FmiVersion::Fmi3).unwrap_err();
        assert!(
            e.contains("needs glibc 2.34, newer than the 2.17 baseline"),
            "{e}"
        );
        // more than 2.17 is refused on both architectures, 2.17 and older (numerically) not
        for (p, v, ok) in [
            (Platform::X86_64Linux, Some("GLIBC_2.35"), false),
            (Platform::X86_64Linux, Some("GLIBC_2.18"), false),
            (Platform::X86_64Linux, Some("GLIBC_2.17"), true),
            (Platform::X86_64Linux, Some("GLIBC_2.14"), true),
            (Platform::Aarch64Linux, Some("GLIBC_2.3.4"), true),
            (Platform::Aarch64Linux, None, true),
        ] {
            let mut s = slice(p, &all);
            s.glibc = v.and_then(GlibcVersion::from_version_name);
            assert_eq!(check_slice(&s, FmiVersion::Fmi3).is_ok(), ok, "{p} {v:?}");
        }
    }

    #[test]
    fn reads_this_test_binary_as_an_x86_64_linux_elf() {
        let exe = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let s = inspect(&exe, &[Platform::X86_64Linux]).unwrap();
        assert_eq!(s[0].platform, Platform::X86_64Linux);
        assert!(
            s[0].libraries.iter().any(|l| l.starts_with("libc.so")),
            "{:?}",
            s[0].libraries
        );
        let e = inspect(&exe, &[Platform::X86_64Windows]).unwrap_err();
        assert!(
            e.contains("is for x86_64-linux, expected x86_64-windows"),
            "{e}"
        );
        assert!(inspect(&exe, &[Platform::X86_64Darwin, Platform::Aarch64Darwin]).is_err());
    }
}
