"""The FMUs' win64 and aarch64-linux binaries give bit-identical results to linux64's.

An independent C importer (tests/cross/master.c, FMI 2.0 and 3.0, computing only with
+, -, *, /) is built for linux64 (gcc), win64 (x86_64-w64-mingw32-gcc, run under wine64)
and aarch64-linux (aarch64-linux-gnu-gcc, run under qemu-aarch64); the linux64 build also runs
with glibc's FMA/AVX2/AVX-512 kernels turned off (``linux64-no-fma``: another x86_64 CPU,
for glibc picks its libm kernels by CPU). On each it runs

* the closed loop of the controller FMU against the plant FMU (the FMI 2.0 pair and the
  FMI 3.0 pair), 10 s at the controller's sample period, and
* the reference experiment of each FMU alone (its ``_in.csv``, tests/python/reference.py),

printing every value as the hex of its IEEE bits: every line must equal linux64's, and
the reference experiment must match the stored ``_ref.csv`` as
test_reference_results.py requires. The FMUs are unpacked below a folder whose name has
a space and non-ASCII characters. Under wine, the resource locations Windows hosts pass
are tried too (``file:///C:/``, ``file:///Z:/`` percent-escaped, ``file://server/share``,
FMI 3.0 paths with backslashes, with and without the trailing separator).

Bit-identity asks that an FMU's results not depend on the platform's libm, and today they
do: none of these sin is correctly rounded everywhere, and they round some arguments
differently. sin(0x3fdc5fa61d193171) (q_l at 1.53 s): glibc (x86_64 FMA and SSE2 kernels,
aarch64) 0x3fdb74087820b05e, wine's msvcrt.dll ...b05f; sin(0x3fdfd5e6f83fe1d5) (q_l at
2.264 s): glibc x86_64 FMA kernel, aarch64 and wine 0x3fde89f017cc4282, glibc's SSE2 kernel
(a CPU without FMA) ...4281. Both show in the plant's outputs.

Nothing is skipped: a missing tool (compiler, wine64, qemu-aarch64) or a missing binary
folder in an FMU fails, naming what is missing (tests/run provisions the tools and
fmu-build puts every platform's binary into the FMUs). Wine 8.0 lacks
bcryptprimitives.dll (ProcessPrng, which Rust's std imports): a test-only stand-in
(tests/cross/bcryptprimitives.c) is built next to master.exe; no FMU may contain it.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv

import reference as ref
from conftest import CONTROLLER, PLANT, REPO, fmu3_path, fmu_path

CROSS = REPO / "tests" / "cross"
CFLAGS = ["-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
H = 1e-3  # the controller's sample period (its DefaultExperiment stepSize)
T_END = 10.0
STEPS = round(T_END / H)
# u_m of the closed loop: piecewise constant, (from step k, value), exact binary values
U_M = [(0, 0.0), (500, 0.5), (3000, -0.5), (6000, 0.25)]
# a folder name with a space, Latin-1 and non-Latin-1 characters (LoadLibraryA could not)
ODD = "fmu dir é ü Ω 日本"
VERSIONS = (2, 3)
# linux64-no-fma: the linux64 binaries with glibc told that the CPU has no FMA, AVX2 or
# AVX-512 (glibc picks its libm kernels, sin and cos among them, by CPU feature)
CROSS_PLATFORMS = ("win64", "aarch64-linux", "linux64-no-fma")
NO_FMA = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"}  # as tests/run's OTHER_CPU_GLIBC
WINE_ENV = {"WINEDEBUG": "-all", "LC_ALL": "C.UTF-8"}


@dataclass(frozen=True)
class Platform:
    compiler: str
    libs: tuple[str, ...]
    folders: dict  # FMI version -> binaries/<folder>
    suffix: str  # the binary's file name suffix
    exe: str

    def folder(self, version: int) -> str:
        return self.folders[version]


PLATFORMS = {
    "linux64": Platform("gcc", ("-ldl",), {2: "linux64", 3: "x86_64-linux"}, ".so", "master"),
    "win64": Platform("x86_64-w64-mingw32-gcc", (), {2: "win64", 3: "x86_64-windows"}, ".dll", "master.exe"),
    "aarch64-linux": Platform("aarch64-linux-gnu-gcc", ("-ldl",),
                              {2: "aarch64-linux", 3: "aarch64-linux"}, ".so", "master"),
}
PLATFORMS["linux64-no-fma"] = PLATFORMS["linux64"]


def tool(name: str, *fallbacks: str) -> str:
    """A command on PATH (or at one of the fallback paths); fails the test naming it."""
    found = shutil.which(name) or next((f for f in fallbacks if os.access(f, os.X_OK)), None)
    if found is None:
        pytest.fail(f"{name} is not installed: tests/run provisions it (Debian packages "
                    "gcc-mingw-w64-x86-64, gcc-aarch64-linux-gnu, libc6-dev-arm64-cross, "
                    "wine64, qemu-user)", pytrace=False)
    return found


def wine64() -> str:
    return tool("wine64", "/usr/lib/wine/wine64")


def run_prefix(platform: str, wineprefix: Path | None) -> tuple[list[str], dict]:
    """The command prefix and environment that run one platform's executables here."""
    if platform == "win64":
        return [wine64()], {**os.environ, **WINE_ENV, "WINEPREFIX": str(wineprefix)}
    if platform == "aarch64-linux":
        sysroot = Path("/usr/aarch64-linux-gnu")
        if not (sysroot / "lib" / "ld-linux-aarch64.so.1").exists():
            pytest.fail(f"{sysroot} has no ld-linux-aarch64.so.1: install libc6-dev-arm64-cross "
                        "(tests/run does)", pytrace=False)
        return [tool("qemu-aarch64"), "-L", str(sysroot)], dict(os.environ)
    if platform == "linux64-no-fma":
        return [], {**os.environ, **NO_FMA}
    return [], dict(os.environ)


# ---- building the master ----------------------------------------------------------------
@pytest.fixture(scope="session")
def masters(tmp_path_factory) -> dict[str, Path]:
    """master (and for win64 the stand-in bcryptprimitives.dll beside it) per platform."""
    out = {}
    for name, p in PLATFORMS.items():
        if name == "linux64-no-fma":
            continue  # the linux64 master, run with NO_FMA
        d = tmp_path_factory.mktemp(f"master-{name}")
        exe = d / p.exe
        cc = tool(p.compiler)
        subprocess.run([cc, *CFLAGS, "-o", str(exe), str(CROSS / "master.c"), *p.libs],
                       check=True, timeout=300)
        if name == "win64":
            subprocess.run([cc, *CFLAGS, "-shared", "-o", str(d / "bcryptprimitives.dll"),
                            str(CROSS / "bcryptprimitives.c"), "-ladvapi32"],
                           check=True, timeout=300)
        out[name] = exe
    out["linux64-no-fma"] = out["linux64"]
    return out


@pytest.fixture(scope="session")
def wineprefix(tmp_path_factory) -> Path:
    """A private wine prefix, initialised once per session (wineboot -i is slow)."""
    prefix = tmp_path_factory.mktemp("wineprefix")
    env = {**os.environ, **WINE_ENV, "WINEPREFIX": str(prefix)}
    subprocess.run([wine64(), "wineboot", "-i"], env=env, check=True, timeout=600,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert (prefix / "drive_c" / "windows").is_dir(), f"wineboot -i did not set up {prefix}"
    return prefix


# ---- the FMUs, unpacked below an odd folder name ------------------------------------------
def built_fmu(model: str, version: int) -> Path:
    return fmu_path(model) if version == 2 else fmu3_path(model)


def unpack(fmu: Path, where: Path) -> Path:
    where.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


@pytest.fixture(scope="session")
def unpacked(tmp_path_factory) -> dict[tuple[str, int], Path]:
    root = tmp_path_factory.mktemp("fmus") / ODD
    return {(m, v): unpack(built_fmu(m, v), root / f"fmi{v}" / m)
            for m in (CONTROLLER, PLANT) for v in VERSIONS}


def binary(folder: Path, model: str, version: int, platform: str) -> Path:
    """The platform's binary in an unpacked FMU; fails naming the missing folder."""
    p = PLATFORMS[platform]
    lib = folder / "binaries" / p.folder(version) / f"{model}{p.suffix}"
    if not lib.is_file():
        present = sorted(x.name for x in (folder / "binaries").iterdir())
        pytest.fail(f"the FMI {version}.0 FMU {model} has no binaries/{p.folder(version)}/"
                    f"{lib.name} (its binaries: {present}); build it with "
                    "`cargo run --release -p fmu-build` for every platform", pytrace=False)
    return lib


def host_path(path: Path, platform: str) -> str:
    """The path as the platform's host names it (wine: drive Z: is /)."""
    return "Z:" + str(path).replace("/", "\\") if platform == "win64" else str(path)


def resource_location(folder: Path, version: int, platform: str) -> str:
    """FMI 2.0: a percent-encoded file: URI; FMI 3.0: a path with a trailing separator."""
    res = folder / "resources"
    if version == 2:
        return PureWindowsPath(host_path(res, platform)).as_uri() if platform == "win64" else res.as_uri()
    return host_path(res, platform) + ("\\" if platform == "win64" else "/")


# ---- the plan (tests/cross/master.c reads it on stdin) ------------------------------------
def hexbits(x: float) -> str:
    return struct.pack(">d", x).hex()


def from_hex(s: str) -> float:
    return struct.unpack(">d", bytes.fromhex(s))[0]


@dataclass
class Variables:
    token: str
    inputs: dict  # name -> value reference
    outputs: list  # (value reference, [element names])


def variables(fmu: Path) -> Variables:
    md = read_model_description(str(fmu))
    inputs, outputs = {}, []
    for v in md.modelVariables:
        if v.causality == "input":
            inputs[v.name] = v.valueReference
        elif v.causality == "output" and v.type in ("Real", "Float64"):
            n = int(np.prod([int(d.start) for d in v.dimensions])) if v.dimensions else 1
            names = [v.name] if n == 1 and not v.dimensions else [f"{v.name}[{i + 1}]" for i in range(n)]
            outputs.append((v.valueReference, names))
    return Variables(md.guid, inputs, outputs)


def fmu_section(role: str, model: str, version: int, platform: str, folder: Path,
                inputs: list[str], resources: str | None = None) -> list[str]:
    v = variables(built_fmu(model, version))
    return [
        f"fmu {role}",
        f"library {host_path(binary(folder, model, version, platform), platform)}",
        f"resources {resources or resource_location(folder, version, platform)}",
        f"token {v.token}",
        f"name {model}",
        "in " + " ".join(str(v.inputs[n]) for n in inputs),
        "out " + " ".join(f"{vr}:{len(names)}" for vr, names in v.outputs),
    ]


def closed_plan(version: int, platform: str, unpacked) -> str:
    lines = [f"fmi {version}", "mode closed", f"h {hexbits(H)}", f"steps {STEPS}", "every 1"]
    lines += fmu_section("controller", CONTROLLER, version, platform, unpacked[CONTROLLER, version], ["y", "u_m"])
    lines += fmu_section("plant", PLANT, version, platform, unpacked[PLANT, version], ["u"])
    lines += [f"um {k} {hexbits(x)}" for k, x in U_M]
    return "\n".join(lines) + "\n"


def ref_plan(model: str, version: int, platform: str, folder: Path, *, steps: int = STEPS,
             resources: str | None = None) -> str:
    table = read_csv(folder / "extra" / "org.fmi-standard.fmi-ls-ref" / f"{model}_in.csv")
    names = list(table.dtype.names[1:])
    every = round(ref.OUTPUT_INTERVAL / ref.STEP)
    lines = [f"fmi {version}", "mode ref", f"h {hexbits(ref.STEP)}", f"steps {steps}", f"every {every}"]
    lines += fmu_section("model", model, version, platform, folder, names, resources)
    lines += ["row " + " ".join(hexbits(float(r[n])) for n in table.dtype.names) for r in table]
    return "\n".join(lines) + "\n"


@dataclass
class Run:
    lines: list[str]
    stderr: str
    returncode: int


def run_master(masters, wineprefix_or_none, platform: str, plan: str) -> Run:
    prefix, env = run_prefix(platform, wineprefix_or_none)
    p = subprocess.run([*prefix, str(masters[platform])], input=plan.encode(), env=env,
                       capture_output=True, timeout=600, cwd=masters[platform].parent)
    return Run(p.stdout.decode(errors="replace").splitlines(), p.stderr.decode(errors="replace"),
               p.returncode)


def succeeded(run: Run, what: str) -> list[str]:
    """The sample lines of a run that must have succeeded (ends with END, exit 0)."""
    assert run.returncode == 0 and run.lines[-1:] == ["END"], (
        f"{what}: exit {run.returncode}\n" + "\n".join(run.lines[-3:]) + "\n" + run.stderr[-3000:])
    return run.lines[:-1]


@pytest.fixture(scope="session")
def runner(request, masters, unpacked):
    """runner(platform, plan) -> Run; wine's prefix is set up only when win64 runs."""
    def go(platform: str, plan: str) -> Run:
        prefix = request.getfixturevalue("wineprefix") if platform == "win64" else None
        return run_master(masters, prefix, platform, plan)
    return go


# ---- the cache of linux64's lines, the ones every platform must reproduce --------------------
@pytest.fixture(scope="session")
def native(runner, unpacked):
    cache = {}

    def get(kind: str, model: str, version: int) -> list[str]:
        if (kind, model, version) not in cache:
            plan = (closed_plan(version, "linux64", unpacked) if kind == "closed"
                    else ref_plan(model, version, "linux64", unpacked[model, version]))
            cache[kind, model, version] = succeeded(runner("linux64", plan), f"linux64 {kind} {model}")
        return cache[kind, model, version]
    return get


def first_difference(a: list[str], b: list[str], names: list[str]) -> str:
    """Where two runs' lines first differ, and which signals differ in how many samples."""
    if len(a) != len(b):
        return f"{len(a)} vs {len(b)} samples"
    x = np.array([[int(h, 16) for h in line.split()] for line in a], dtype=np.uint64)
    y = np.array([[int(h, 16) for h in line.split()] for line in b], dtype=np.uint64)
    if x.shape != y.shape:
        return f"rows of {x.shape[1]} vs {y.shape[1]} values"
    rows = np.flatnonzero(np.any(x != y, axis=1))
    if len(rows) == 0:
        return "no difference"
    per_signal = [f"{n} ({np.count_nonzero(x[:, c] != y[:, c])} samples)"
                  for c, n in enumerate(names) if np.any(x[:, c] != y[:, c])]
    return (f"{len(rows)} of {len(a)} samples differ, the first at t = "
            f"{from_hex(a[rows[0]].split()[0]):g} s; signals: {', '.join(per_signal)}")


def closed_loop_names(version: int) -> list[str]:
    return ["time"] + [n for m in (PLANT, CONTROLLER)
                       for _, ns in variables(built_fmu(m, version)).outputs for n in ns]


def ref_names(model: str, version: int) -> list[str]:
    return ["time"] + [n for _, ns in variables(built_fmu(model, version)).outputs for n in ns]


# ---- the tests ----------------------------------------------------------------------------
@pytest.mark.parametrize("model", [CONTROLLER, PLANT])
@pytest.mark.parametrize("version", VERSIONS)
def test_no_fmu_ships_the_test_only_stand_in(model, version):
    with zipfile.ZipFile(built_fmu(model, version)) as z:
        shipped = [n for n in z.namelist() if "bcryptprimitives" in n.lower()]
    assert not shipped, f"the test-only stand-in is in the FMU: {shipped}"


@pytest.mark.parametrize("version", VERSIONS)
def test_closed_loop_on_linux64_is_real(native, version):
    lines = native("closed", "", version)
    assert len(lines) == STEPS + 1
    cols = np.array([[from_hex(x) for x in line.split()] for line in lines])
    assert np.all(np.isfinite(cols))
    y = cols[:, 1]
    n_plant = sum(len(names) for _, names in variables(built_fmu(PLANT, version)).outputs)
    u = cols[:, 1 + n_plant]
    # the loop follows the last set-point (0.25 rad from 6 s on) and u moves
    assert abs(y[-1] - U_M[-1][1]) < 0.05, y[-1]
    assert np.ptp(u) > 0.1 and np.max(np.abs(u)) <= 0.94 + 1e-12


def test_fmi2_and_fmi3_closed_loops_are_the_same(native):
    assert native("closed", "", 2) == native("closed", "", 3), first_difference(
        native("closed", "", 2), native("closed", "", 3), closed_loop_names(2))


@pytest.mark.parametrize("platform", CROSS_PLATFORMS)
@pytest.mark.parametrize("version", VERSIONS)
def test_closed_loop_is_bit_identical_to_linux64(runner, native, unpacked, platform, version):
    lines = succeeded(runner(platform, closed_plan(version, platform, unpacked)),
                      f"{platform} FMI {version}.0 closed loop")
    expected = native("closed", "", version)
    assert lines == expected, first_difference(expected, lines, closed_loop_names(version))


def as_result(lines: list[str], outputs: list) -> np.ndarray:
    names = [n for _, ns in outputs for n in ns]
    arr = np.zeros(len(lines), dtype=[("time", float)] + [(n, float) for n in names])
    for k, line in enumerate(lines):
        arr[k] = tuple(from_hex(x) for x in line.split())
    return arr


@pytest.mark.parametrize("platform", ["linux64", *CROSS_PLATFORMS])
@pytest.mark.parametrize("model", [CONTROLLER, PLANT])
@pytest.mark.parametrize("version", VERSIONS)
def test_reference_experiment(runner, native, unpacked, platform, model, version):
    folder = unpacked[model, version]
    lines = (native("ref", model, version) if platform == "linux64" else
             succeeded(runner(platform, ref_plan(model, version, platform, folder)),
                       f"{platform} FMI {version}.0 {model} reference experiment"))
    if platform != "linux64":
        expected = native("ref", model, version)
        assert lines == expected, first_difference(expected, lines, ref_names(model, version))
    result = as_result(lines, variables(built_fmu(model, version)).outputs)
    stored = read_csv(ref.MODELS[model].file("_ref.csv"))
    problems = ref.compare(result, stored)
    assert not problems, "\n".join(problems)


# ---- the resource locations Windows hosts pass (the controller reads resources/config.toml
# ---- at instantiation: a location it cannot use fails the instantiation) -------------------
SHORT = 40  # steps of the short reference experiment (outputs at 0, 20 and 40 ms)


@pytest.fixture(scope="session")
def on_drive_c(wineprefix) -> dict[int, Path]:
    """The controller FMUs unpacked on wine's drive C: (``$WINEPREFIX/drive_c``)."""
    return {v: unpack(built_fmu(CONTROLLER, v), wineprefix / "drive_c" / ODD / f"fmi{v}")
            for v in VERSIONS}


def drive_c_path(path: Path, wineprefix: Path) -> PureWindowsPath:
    return PureWindowsPath("C:\\", *path.relative_to(wineprefix / "drive_c").parts)


def z_path(path: Path) -> PureWindowsPath:
    return PureWindowsPath(host_path(path, "win64"))


# (id, FMI version, where the FMU is unpacked, the resource location made of its
# resources folder as a PureWindowsPath)
GOOD_LOCATIONS = [
    ("fmi2-file-C-percent-escaped", 2, "C", lambda p: p.as_uri()),
    ("fmi2-file-Z-percent-escaped", 2, "Z", lambda p: p.as_uri()),
    ("fmi2-file-localhost-Z", 2, "Z", lambda p: p.as_uri().replace("file:///", "file://localhost/")),
    ("fmi2-plain-windows-path", 2, "Z", str),
    ("fmi3-backslashes-trailing-separator", 3, "Z", lambda p: str(p) + "\\"),
    ("fmi3-backslashes-no-trailing-separator", 3, "Z", str),
    ("fmi3-C-backslashes-trailing-separator", 3, "C", lambda p: str(p) + "\\"),
    ("fmi3-forward-slashes-trailing-separator", 3, "Z", lambda p: p.as_posix() + "/"),
]


@pytest.mark.parametrize("case", GOOD_LOCATIONS, ids=[c[0] for c in GOOD_LOCATIONS])
def test_windows_resource_location_is_used(runner, native, unpacked, on_drive_c, wineprefix, case):
    _, version, drive, form = case
    folder = on_drive_c[version] if drive == "C" else unpacked[CONTROLLER, version]
    res = folder / "resources"
    location = form(drive_c_path(res, wineprefix) if drive == "C" else z_path(res))
    run = runner("win64", ref_plan(CONTROLLER, version, "win64", folder, steps=SHORT,
                                   resources=location))
    lines = succeeded(run, f"resource location {location!r}")
    assert lines == native("ref", CONTROLLER, version)[:3]


@pytest.mark.parametrize("platform", ["linux64", "aarch64-linux"])
def test_fmi3_resource_path_without_trailing_separator(runner, native, unpacked, platform):
    folder = unpacked[CONTROLLER, 3]
    run = runner(platform, ref_plan(CONTROLLER, 3, platform, folder, steps=SHORT,
                                    resources=str(folder / "resources")))
    assert succeeded(run, platform) == native("ref", CONTROLLER, 3)[:3]


UNC = r"\\server\share\fmu dir é\resources"


@pytest.mark.parametrize("version, location, named", [
    # FMI 2.0: the URI of a UNC share is the UNC path (fmi-layer/src/uri.rs); it does not
    # exist here, so reading config.toml fails and the message names that path
    (2, "file://server/share/fmu%20dir%20%C3%A9/resources", UNC + "\\config.toml"),
    (3, UNC + "\\", UNC + "\\"),
], ids=["fmi2-file-server-share", "fmi3-unc-path"])
def test_unc_resource_location_is_refused_naming_the_path(runner, unpacked, version, location, named):
    run = runner("win64", ref_plan(CONTROLLER, version, "win64", unpacked[CONTROLLER, version],
                                   steps=SHORT, resources=location))
    assert run.returncode == 1 and run.lines[:1] == [f"FAIL instantiate returned NULL: {CONTROLLER}"], (
        run.lines[:3], run.stderr[-2000:])
    assert named in run.stderr, run.stderr[-2000:]


@pytest.mark.parametrize("version", VERSIONS)
def test_master_fails_on_a_refused_call(runner, unpacked, version):
    """The master reports a refused call and exits 1 (so that its successes mean something)."""
    token = variables(built_fmu(CONTROLLER, version)).token
    plan = ref_plan(CONTROLLER, version, "linux64", unpacked[CONTROLLER, version], steps=SHORT)
    run = runner("linux64", plan.replace(f"token {token}", "token {00000000-0000-0000-0000-000000000000}"))
    assert run.returncode == 1 and run.lines == [f"FAIL instantiate returned NULL: {CONTROLLER}"], run.lines
    assert "00000000-0000-0000-0000-000000000000" in run.stderr, run.stderr[-2000:]
