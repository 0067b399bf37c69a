"""Every FMU carries a binary for every platform, and each binary is what it must be.

fmu-build checks each binary before it packages it (fmu-build/src/binary.rs) and
``fmu-build --inspect`` repeats those checks on a built FMU; this file runs that, and
also looks at the binaries with other tools, independently of fmu-build's code:

- the layout: FMI 2.0 ``linux64``, ``win64``, ``darwin64`` (universal x86_64 + arm64),
  ``aarch64-linux``, ``aarch64-darwin`` (FMI 2.0.4's tuples for platforms FMI 2.0 does not
  name); FMI 3.0 ``x86_64-linux``, ``aarch64-linux``, ``x86_64-windows``,
  ``x86_64-darwin``, ``aarch64-darwin``; and nothing else;
- fmpy's own platform list for each FMU names every platform;
- LLVM's readers (``llvm-readobj-14``, ``llvm-objdump-14``, ``llvm-lipo-14``; Debian
  llvm-14, installed by fmu-build/provision-toolchains): the format and architecture of
  each file, the DLLs a Windows binary imports (system DLLs only), the libraries a macOS
  slice links (libSystem only), its minimum macOS, its code signature (arm64);
- ``aarch64-linux-gnu-objdump -T``: the aarch64 Linux binaries need glibc 2.17 at most
  (the x86_64 ones: tests/python/test_glibc_baseline.py);
- the test-only ProcessPrng stand-in of the wine tests (tests/cross/bcryptprimitives.c)
  is in no FMU.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest

from conftest import MODELS, REPO, fmu3_path, fmu_path

FMI2_FOLDERS = {
    "linux64": "so",
    "aarch64-linux": "so",
    "win64": "dll",
    "darwin64": "dylib",
    "aarch64-darwin": "dylib",
}
FMI3_FOLDERS = {
    "x86_64-linux": "so",
    "aarch64-linux": "so",
    "x86_64-windows": "dll",
    "x86_64-darwin": "dylib",
    "aarch64-darwin": "dylib",
}
# what each folder's file is, as llvm-readobj prints its Format line (darwin64: both)
FORMATS = {
    "linux64": ["elf64-x86-64"],
    "x86_64-linux": ["elf64-x86-64"],
    "aarch64-linux": ["elf64-littleaarch64"],
    "win64": ["COFF-x86-64"],
    "x86_64-windows": ["COFF-x86-64"],
    "x86_64-darwin": ["Mach-O 64-bit x86-64"],
    "aarch64-darwin": ["Mach-O arm64"],
    "darwin64": ["Mach-O 64-bit x86-64", "Mach-O arm64"],
}
WINDOWS_SYSTEM_DLLS = {
    "kernel32.dll", "ntdll.dll", "msvcrt.dll", "ws2_32.dll", "userenv.dll", "advapi32.dll",
    "bcrypt.dll", "bcryptprimitives.dll", "api-ms-win-core-synch-l1-2-0.dll",
}
MACOS_MIN = {"x86_64": (10, 12), "arm64": (11, 0)}

ALL_FMUS = [(2, m) for m in MODELS] + [(3, m) for m in MODELS]


def fmu_of(version: int, model: str) -> Path:
    return fmu_path(model) if version == 2 else fmu3_path(model)


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is missing: fmu-build/provision-toolchains installs it "
                    "(tests/run runs it)", pytrace=False)
    return path


def run(*cmd: str) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, f"{cmd}: {done.stderr}"
    return done.stdout


@pytest.fixture(scope="module", params=ALL_FMUS, ids=lambda p: f"fmi{p[0]}-{p[1]}")
def fmu(request):
    version, model = request.param
    return version, model, fmu_of(version, model)


def binaries(path: Path) -> dict[str, str]:
    """{folder: archive name} of the binaries in the FMU at ``path``."""
    with zipfile.ZipFile(path) as z:
        names = [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]
    return {n.split("/")[1]: n for n in names}


def test_every_platform_folder_and_nothing_else(fmu):
    version, model, path = fmu
    folders = FMI2_FOLDERS if version == 2 else FMI3_FOLDERS
    found = binaries(path)
    assert sorted(found) == sorted(folders), path
    for folder, ext in folders.items():
        assert found[folder] == f"binaries/{folder}/{model}.{ext}"


def test_fmpy_lists_every_platform(fmu):
    _, _, path = fmu
    # fmpy 0.3.32's supported_platforms() names platforms in FMI 2.0's words whatever
    # the FMU's version (x86_64-linux -> linux64, x86_64-windows -> win64, any *-darwin
    # folder -> darwin64) and has no name for aarch64 Linux (the README's importer
    # table): every platform it can name is listed, for both versions
    assert sorted(fmpy.supported_platforms(str(path))) == ["darwin64", "linux64", "win64"]


def test_fmu_build_inspect_passes_every_binary(fmu):
    version, _, path = fmu
    cargo = shutil.which("cargo")
    assert cargo, "cargo is on PATH in tests/run"
    done = subprocess.run(
        [cargo, "run", "--quiet", "--release", "-p", "fmu-build", "--", "--inspect", str(path)],
        capture_output=True, text=True, cwd=REPO,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    # one line a slice: FMI 2.0's darwin64 has two
    assert len(lines) == (6 if version == 2 else 5), done.stdout
    assert not any("FAILED" in line for line in lines), done.stdout


def extract(path: Path, name: str, tmp_path: Path) -> Path:
    with zipfile.ZipFile(path) as z:
        return Path(z.extract(name, tmp_path))


def test_llvm_sees_the_format_and_architecture_of_each_file(fmu, tmp_path):
    _, _, path = fmu
    readobj = tool("llvm-readobj-14")
    for folder, name in binaries(path).items():
        f = extract(path, name, tmp_path)
        formats = re.findall(r"^Format: (.+)$", run(readobj, "--file-headers", str(f)), re.M)
        assert sorted(formats) == sorted(FORMATS[folder]), (folder, formats)


def test_windows_binaries_import_only_system_dlls(fmu, tmp_path):
    version, _, path = fmu
    readobj = tool("llvm-readobj-14")
    folder = "win64" if version == 2 else "x86_64-windows"
    f = extract(path, binaries(path)[folder], tmp_path)
    imports = {m.lower() for m in re.findall(r"Name: (\S+\.dll)", run(readobj, "--coff-imports", str(f)))}
    assert imports, "no import found: the parser is wrong"
    assert imports <= WINDOWS_SYSTEM_DLLS, sorted(imports - WINDOWS_SYSTEM_DLLS)
    assert "kernel32.dll" in imports
    # no runtime DLL of the toolchain to ship beside it
    assert not any(d.startswith(("libgcc", "libwinpthread", "libstdc++", "vcruntime")) for d in imports)


def macho_slices(objdump: str, lipo: str, f: Path) -> dict[str, str]:
    """{arch: load commands text} of each slice of a thin or universal Mach-O file."""
    archs = run(lipo, "-archs", str(f)).split()
    return {a: run(objdump, "--macho", f"--arch={a}", "--private-headers", str(f)) for a in archs}


def test_macos_slices_link_only_libsystem_state_their_minimum_os_and_arm64_is_signed(fmu, tmp_path):
    version, _, path = fmu
    objdump, lipo = tool("llvm-objdump-14"), tool("llvm-lipo-14")
    folders = ["darwin64", "aarch64-darwin"] if version == 2 else ["x86_64-darwin", "aarch64-darwin"]
    seen = []
    for folder in folders:
        f = extract(path, binaries(path)[folder], tmp_path / folder)
        for arch, headers in macho_slices(objdump, lipo, f).items():
            seen.append((folder, arch))
            dylibs = re.findall(r"cmd LC_LOAD_DYLIB\s+cmdsize \d+\s+name (\S+)", headers)
            assert dylibs == ["/usr/lib/libSystem.B.dylib"], (folder, arch, dylibs)
            # LC_BUILD_VERSION (macOS 10.14 and later) or, for older minimums such as
            # x86_64's 10.12, LC_VERSION_MIN_MACOSX
            minos = (re.search(r"cmd LC_BUILD_VERSION.*?minos (\d+)\.(\d+)", headers, re.S)
                     or re.search(r"cmd LC_VERSION_MIN_MACOSX\s+cmdsize \d+\s+version (\d+)\.(\d+)", headers))
            assert minos, (folder, arch, "no minimum macOS version")
            assert (int(minos[1]), int(minos[2])) <= MACOS_MIN[arch], (folder, arch, minos[0])
            if arch == "arm64":
                assert "cmd LC_CODE_SIGNATURE" in headers, (folder, arch)
    want = ([("darwin64", "x86_64"), ("darwin64", "arm64"), ("aarch64-darwin", "arm64")]
            if version == 2 else [("x86_64-darwin", "x86_64"), ("aarch64-darwin", "arm64")])
    assert sorted(seen) == sorted(want)


def test_aarch64_linux_binaries_need_at_most_glibc_2_17(fmu, tmp_path):
    _, _, path = fmu
    objdump = tool("aarch64-linux-gnu-objdump")
    f = extract(path, binaries(path)["aarch64-linux"], tmp_path)
    out = run(objdump, "-T", str(f))
    versions = {tuple(int(p) for p in v.split(".")) for v in re.findall(r"\bGLIBC_(\d+(?:\.\d+)+)", out)}
    assert versions, "no GLIBC version found: the parser is wrong"
    assert max(versions) <= (2, 17), sorted(versions)


@pytest.mark.parametrize("version,model", ALL_FMUS)
def test_no_fmu_contains_the_test_only_processprng_stand_in(version, model):
    with zipfile.ZipFile(fmu_of(version, model)) as z:
        names = [n.lower() for n in z.namelist()]
    assert not any("bcryptprimitives" in n for n in names), names



# The symbols every zig-linked macOS dylib exports besides the FMI functions (Mach-O's
# leading "_" removed): zig's linker defines the image header and __dso_handle, and zig's
# compiler-rt brings the two OS-version queries. fmu-build's binary.rs allows these four
# (MACOS_LINKER_SYMBOLS) and nothing else; this reads the exports with LLVM's tools.
MACOS_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle", "__isOSVersionAtLeast",
                        "__isPlatformVersionAtLeast"}


def exported_names(f: Path) -> dict[str, set[str]]:
    """{architecture or format: exported names} of each slice of the binary ``f``."""
    readobj = tool("llvm-readobj-14")
    header = run(readobj, "--file-headers", str(f))
    if "Format: elf64" in header:
        out = run(tool("llvm-nm-14"), "-D", "--defined-only", "--format=just-symbols", str(f))
        return {"elf": set(out.split())}
    if "Format: COFF" in header:
        out = run(readobj, "--coff-exports", str(f))
        return {"coff": set(re.findall(r"^\s*Name: (\S+)$", out, re.M))}
    objdump, lipo = tool("llvm-objdump-14"), tool("llvm-lipo-14")
    archs = run(lipo, "-archs", str(f)).split()
    slices = {}
    for arch in archs:
        out = run(objdump, "--macho", f"--arch={arch}", "--exports-trie", str(f))
        names = re.findall(r"^0x[0-9A-Fa-f]+\s+_(\S+)", out, re.M)
        slices[arch] = set(names)
    return slices


def test_every_binary_exports_exactly_the_fmi_functions(fmu, tmp_path):
    # (stop 16: the macOS dylibs exported about 1 800 of Rust's own symbols as well)
    from test_fmi3_files import FMI3_FUNCTIONS
    from test_fmu_files import FMI2_CS_FUNCTIONS

    version, _, path = fmu
    want = set(FMI2_CS_FUNCTIONS if version == 2 else FMI3_FUNCTIONS)
    assert len(want) == (34 if version == 2 else 75)
    seen = 0
    for folder, name in binaries(path).items():
        f = extract(path, name, tmp_path / folder)
        for kind, names in exported_names(f).items():
            assert names, (folder, kind, "no export found: the parser is wrong")
            extra = names - want
            if "darwin" in folder:
                extra -= MACOS_LINKER_SYMBOLS
            assert want <= names, (folder, kind, sorted(want - names))
            assert not extra, (folder, kind, len(extra), sorted(extra)[:10])
            seen += 1
    assert seen == (6 if version == 2 else 5)
