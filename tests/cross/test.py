#!/usr/bin/env python3
"""flexjoint-run on the lab platforms, run here under emulation: Windows (x86_64) under
wine64, aarch64 Linux under qemu-aarch64. Tests what tests/cross/build staged.

  tests/cross/test.py [--platform windows|aarch64 ...] [--soak-runs N]

For each platform:
  fast        the emulated backend in --fast (offline) tracks, and its log is identical
              to the x86_64 Linux runner's, byte for byte in every column but work_ns
              (the wall-clock time of each period's work)
  subcommands the fmu backend (the plant FMU's binary for the platform) in --fast, `plot`
              and `cosim`: the x86_64 Linux runner's log, PNG and result line, byte for
              byte (but work_ns)
  sequence    the hil backend against the mock HIL (built for that platform): its start
              and stop call sequences (names and arguments) are the x86_64 Linux ones
  stop paths  Windows: Ctrl-C, Ctrl-Break, the console closed, logoff and shutdown
              (delivered as Windows delivers them, through --inject-console-event: wine
              8.0 does not pass GenerateConsoleCtrlEvent on to another process, and no
              process can close another's console); aarch64: SIGINT, SIGTERM, SIGHUP, SIGQUIT to the process under qemu;
              both: a read failure, a write failure, a stall past --max-skip, a failing
              zero write, a panic: each stops with the output zeroed (or the watchdog armed
              at 0 V), the documented exit code and the stop record of the log's summary
              file (LOG.summary.json)
  soak        tests/soak_runner.py on that platform (--soak-runs runs; 0 energized-and-
              unguarded exits, every exit code and stop as documented)
The Windows binaries run through tests/cross/wine-run (the test command's one wine
runner: private prefix, the test-only ProcessPrng stand-in), the aarch64 ones under
qemu-aarch64 with the aarch64 sysroot. The FMU is fmu-build's target/fmu/UdeSmcController.fmu
(linux64, win64 and aarch64-linux binaries).
Timing under wine or qemu is not the timing of a Windows PC or an ARM board: only
function is tested here (runner/README.md, "Platforms").
Standard-library Python only. Exits 1 on any failure.
"""

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import soak_runner  # noqa: E402

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
if not TARGET.is_absolute():
    TARGET = ROOT / TARGET
CROSS = Path(os.environ.get("CROSS", TARGET / "cross"))
FMU = ROOT / "target" / "fmu" / "UdeSmcController.fmu"  # fmu-build's, as tests/cross/build says
NATIVE = CROSS / "stage" / "x86_64-linux"

PLATFORMS = {
    "windows": dict(stage=CROSS / "stage" / "x86_64-windows", exe="flexjoint-run.exe",
                    lib="mock-hil/hil.dll", wrap=[str(ROOT / "tests" / "cross" / "wine-run")]),
    "aarch64": dict(stage=CROSS / "stage" / "aarch64-linux", exe="flexjoint-run",
                    lib="mock-hil/libhil.so", wrap=["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"]),
}

FAILURES = []


def check(ok, what):
    print(("ok      " if ok else "FAILED  ") + what, flush=True)
    if not ok:
        FAILURES.append(what)
    return ok


def env_for(plat):
    # (wine-run finds the target dir through CARGO_TARGET_DIR, as this script does)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOCK_HIL_")}
    env["CARGO_TARGET_DIR"] = str(TARGET)
    return env


def runner_cmd(plat):
    p = PLATFORMS[plat]
    return p["wrap"] + [str(p["stage"] / p["exe"])]


def read_log(path):
    """The CSV's header and rows (as the text of each value), and the stop record of its
    summary file (None if there is none)."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [l.split(",") for l in lines[1:]]
    summary = soak_runner.summary_file(path)
    return header, rows, summary["stop"] if summary else None


def both_logs(plat, args, d, what):
    """Run `args` with the x86_64 Linux runner and with this platform's, each writing its
    own log into d. None if either run fails (a failed check, named `what`); else the two
    runs and whether their logs are equal in every column but work_ns (the wall-clock time
    of each period's work) with the same stop record in their summary files, and the
    number of rows. The values' text is Rust's shortest round-trip form: equal text is
    equal bits."""
    a = subprocess.run([str(NATIVE / "flexjoint-run"), *args, "--log", str(d / "native.csv")],
                       capture_output=True, text=True)
    b = subprocess.run([*runner_cmd(plat), *args, "--log", str(d / "cross.csv")],
                       capture_output=True, text=True, env=env_for(plat))
    if not check(a.returncode == 0 and b.returncode == 0,
                 f"{plat} {what}: both runs complete (exit {a.returncode} / {b.returncode}) {b.stderr[-400:]}"):
        return None
    ha, ra, fa = read_log(d / "native.csv")
    hb, rb, fb = read_log(d / "cross.csv")
    w = ha.index("work_ns")
    strip = lambda rows: [r[:w] + r[w + 1:] for r in rows]
    same = ha == hb and strip(ra) == strip(rb) and fa == fb and fa is not None
    return a, b, same, len(ra)


def fast(plat, d):
    args = ["--fmu", str(FMU), "--fast", "--duration", "3", "--quiet", "--reference", "square:0.5:2"]
    runs = both_logs(plat, args, d, "fast")
    if runs is None:
        return
    a, b, same, rows = runs
    check(same and rows == 3000,
          f"{plat} fast: log bit-identical to x86_64 Linux's in every column but work_ns, "
          f"and the same stop record ({rows} rows)")
    # and it tracks: the summary's RMS of the native run, printed by both
    rms = lambda out: [l for l in out.splitlines() if l.startswith("RMS")]
    check(rms(a.stdout) == rms(b.stdout) and rms(b.stdout),
          f"{plat} fast: the same RMS model-following error: {rms(b.stdout)}")


def subcommands(plat, d):
    """The other backend and subcommands, against the x86_64 Linux runner: the fmu backend
    (the plant FMU's binary for this platform) in --fast, the batch co-simulation master
    (`cosim`: both FMUs loaded by the batch importer) and `plot`: the same log, the same
    result lines, the same PNG, byte for byte."""
    plant = ROOT / "target" / "fmu" / "FlexibleJoint.fmu"
    args = ["--fmu", str(FMU), "--backend", "fmu", "--plant-fmu", str(plant), "--fast",
            "--duration", "2", "--quiet"]
    native, cross = [str(NATIVE / "flexjoint-run")], runner_cmd(plat)
    env = env_for(plat)
    runs = both_logs(plat, args, d, "fmu backend")
    if runs is not None:
        check(runs[2] and runs[3] == 2000,
              f"{plat} fmu backend: the plant FMU's {plat} binary gives the x86_64 Linux log "
              f"in every column but work_ns, and the same stop record ({runs[3]} rows)")
        log = str(d / "native.csv")
        pa = subprocess.run([*native, "plot", log, "-o", str(d / "n.png")],
                            capture_output=True, text=True)
        pb = subprocess.run([*cross, "plot", log, "-o", str(d / "c.png")],
                            capture_output=True, text=True, env=env)
        same = (pa.returncode == 0 and pb.returncode == 0 and (d / "c.png").exists()
                and (d / "n.png").read_bytes() == (d / "c.png").read_bytes())
        check(same, f"{plat} plot: the same PNG as x86_64 Linux's (exit {pa.returncode} / {pb.returncode}) {pb.stderr[-300:]}")
    spec = json.dumps({"id": 1, "controller": str(FMU), "plant": str(plant), "h": 0.001,
                       "t_end": 1.0, "controller_parameters": {"filter_order": 2}}) + "\n"
    ca = subprocess.run([*native, "cosim"], input=spec, capture_output=True, text=True)
    cb = subprocess.run([*cross, "cosim"], input=spec, capture_output=True, text=True, env=env)
    ok = (ca.returncode == 0 and cb.returncode == 0 and ca.stdout == cb.stdout
          and json.loads(cb.stdout or "{}").get("status") == "ok")
    check(ok, f"{plat} cosim: the same result line as x86_64 Linux's: {cb.stdout.strip()[:200]} {cb.stderr[-300:]}")


# Under wine (its timers go through wineserver) and qemu the loop routinely wakes tens of
# milliseconds late: the functional runs lift the stall and overrun limits (the stall
# test sets its own), as they are not what is tested here.
MAX_SKIP = "100000"


def hil_cmd(cmd, d, duration, extra=(), max_skip=MAX_SKIP):
    return [*cmd, "--fmu", str(FMU), "--backend", "hil", "--volts-per-amp", "1.0",
            "--log", str(d / "log.csv"), "--quiet", "--duration", str(duration),
            "--max-overruns", "100000", "--max-skip", max_skip, *extra]


def hil_env(plat, d, extra=None):
    env = env_for(plat) if plat else {k: v for k, v in os.environ.items()
                                      if not k.startswith("MOCK_HIL_")}
    env.update(MOCK_HIL_RECORD=str(d / "record.txt"), MOCK_HIL_STATE=str(d / "state.txt"))
    env.update(extra or {})
    return env


def sequence(calls):
    """The start sequence (up to the first read) and the stop sequence (after the last
    reload) as (name, args) pairs."""
    names = [c[0] for c in calls]
    first = names.index("hil_read_encoder")
    last = len(names) - 1 - names[::-1].index("hil_watchdog_reload")
    return [(c[0], c[1]) for c in calls[:first]], [(c[0], c[1]) for c in calls[last + 1:]]


def hil_sequence(plat, d):
    dn, dc = d / "native", d / "cross"
    dn.mkdir()
    dc.mkdir()
    lib_native = NATIVE / "mock-hil" / "libhil.so"
    lib_cross = PLATFORMS[plat]["stage"] / PLATFORMS[plat]["lib"]
    a = subprocess.run(hil_cmd([str(NATIVE / "flexjoint-run")], dn, 0.3, ["--hil-lib", str(lib_native)]),
                       capture_output=True, text=True, env=hil_env(None, dn))
    b = subprocess.run(hil_cmd(runner_cmd(plat), dc, 0.3, ["--hil-lib", str(lib_cross)]),
                       capture_output=True, text=True, env=hil_env(plat, dc))
    if not check(a.returncode == 0 and b.returncode == 0,
                 f"{plat} hil: both runs complete (exit {a.returncode} / {b.returncode}) {b.stderr[-400:]}"):
        return
    sa, sb = sequence(soak_runner.record(dn / "record.txt")), sequence(soak_runner.record(dc / "record.txt"))
    check(sa[0] == sb[0] and len(sa[0]) >= 8,
          f"{plat} hil: start sequence identical to x86_64 Linux's ({' -> '.join(n for n, _ in sb[0])})")
    check(sa[1] == sb[1] and sb[1][:1] == [("hil_write_analog", "ch=0 v=0")] and sb[1][-1][0] == "hil_close",
          f"{plat} hil: stop sequence identical ({' -> '.join(n for n, _ in sb[1])})")


def wait_reloads(rec, n, p, timeout=60):
    t0 = time.monotonic()
    while soak_runner.reloads(rec) < n and p.poll() is None and time.monotonic() - t0 < timeout:
        time.sleep(0.005)


def stop_case(plat, d, name, extra_args=(), env_extra=None, action=None, expect_code=None,
              expect_foot=None, expect_state="zeroed", max_skip=MAX_SKIP):
    """One hil run with one stop path; checks safety, exit code and stop record."""
    d = d / name
    d.mkdir()
    p_ = PLATFORMS[plat]
    lib = p_["stage"] / p_["lib"]
    long = action or any(a.startswith("--inject-console") for a in extra_args)
    cmd = hil_cmd(runner_cmd(plat), d, 30 if long else 2, ["--hil-lib", str(lib), *extra_args],
                  max_skip=max_skip)
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=hil_env(plat, d, env_extra))
    if action:
        wait_reloads(d / "record.txt", 200, p)
        if action.startswith("SIG"):
            p.send_signal(getattr(__import__("signal"), action))
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
    st = soak_runner.state(d / "state.txt")
    calls = soak_runner.record(d / "record.txt")
    zeroed, guarded = soak_runner.card_safety(st, calls)
    try:
        stop = read_log(d / "log.csv")[2]
    except (OSError, IndexError):
        stop = None
    foot = stop["text"] if stop else ""
    safe = zeroed if expect_state == "zeroed" else guarded and not zeroed
    ok = (safe and p.returncode == expect_code and expect_foot in foot
          and stop["exit_code"] == p.returncode)
    check(ok, f"{plat} stop {name}: exit {p.returncode} (want {expect_code}), "
              f"{'zeroed' if zeroed else 'guarded' if guarded else 'ENERGIZED'} (want {expect_state}), {foot!r}"
              + ("" if ok else f"\n{err.decode(errors='replace')[-800:]}"))


def stop_paths(plat, d):
    if plat == "windows":
        # wine 8.0 does not deliver GenerateConsoleCtrlEvent to another process (measured:
        # CTRL_C_EVENT returned success and the child ran on, CTRL_BREAK_EVENT failed with
        # ERROR_INVALID_HANDLE), so every event comes through --inject-console-event
        for ev, code, text in [("ctrl-c", 130, "Ctrl-C (CTRL_C_EVENT)"),
                               ("ctrl-break", 131, "Ctrl-Break (CTRL_BREAK_EVENT)"),
                               ("close", 129, "console closed (CTRL_CLOSE_EVENT)"),
                               ("logoff", 143, "logoff (CTRL_LOGOFF_EVENT)"),
                               ("shutdown", 143, "shutdown (CTRL_SHUTDOWN_EVENT)")]:
            stop_case(plat, d, ev, ["--inject-console-event", f"{ev}@1.5"],
                      expect_code=code, expect_foot=text)
    else:
        for sig, code in [("SIGINT", 130), ("SIGTERM", 143), ("SIGHUP", 129), ("SIGQUIT", 131)]:
            stop_case(plat, d, sig, action=sig, expect_code=code,
                      expect_foot=f"{sig} (signal {code - 128})")
    stop_case(plat, d, "read-failure", env_extra={"MOCK_HIL_FAIL": "hil_read_encoder@100"},
              expect_code=3, expect_foot="SAFETY TRIP: I/O error")
    stop_case(plat, d, "write-failure", env_extra={"MOCK_HIL_FAIL": "hil_write_analog@100"},
              expect_code=3, expect_foot="SAFETY TRIP: I/O error")
    # 400 ms: far past what wine or qemu stall by themselves (--max-skip 200), within a
    # watchdog timeout of 2 s
    stop_case(plat, d, "stall", ["--watchdog-timeout", "2"], max_skip="200",
              env_extra={"MOCK_HIL_STALL": "hil_read_encoder@100:400000"},
              expect_code=3, expect_foot="SAFETY TRIP: stall:")
    stop_case(plat, d, "zero-write-fails", env_extra={"MOCK_HIL_FAIL_ZERO": "always"},
              expect_code=3, expect_foot="watchdog left armed", expect_state="guarded")
    stop_case(plat, d, "panic", ["--inject-panic-at", "100"], expect_code=1,
              expect_foot="error: the loop panicked")


def soak(plat, runs, seed):
    p_ = PLATFORMS[plat]
    cmd = [sys.executable, str(ROOT / "tests" / "soak_runner.py"), "--runs", str(runs),
           "--seed", str(seed), "--platform", plat,
           "--runner", str(p_["stage"] / p_["exe"]), "--hil-lib", str(p_["stage"] / p_["lib"]),
           "--fmu", str(FMU), "--wrap", shlex.join(p_["wrap"]), "--max-skip", "1000",
           "--duration", "4"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env_for(plat))
    print(r.stdout[-3000:], r.stderr[-1500:], flush=True)
    check(r.returncode == 0 and "energized-and-unguarded exits: 0" in r.stdout,
          f"{plat} soak: {runs} runs, 0 energized-and-unguarded, no violation")


# The steps run in a folder of their own each, in this order (then the soak).
STEPS = {"fast": fast, "subcommands": subcommands, "sequence": hil_sequence, "stops": stop_paths}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", action="append", choices=sorted(PLATFORMS))
    ap.add_argument("--soak-runs", type=int, default=56)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", choices=[*STEPS, "soak"], action="append")
    opts = ap.parse_args()
    for plat in opts.platform or sorted(PLATFORMS):
        p_ = PLATFORMS[plat]
        for f in (p_["stage"] / p_["exe"], p_["stage"] / p_["lib"], FMU, NATIVE / "flexjoint-run"):
            if not f.exists():
                sys.exit(f"{f} missing: run tests/cross/build first")
        with tempfile.TemporaryDirectory(prefix=f"cross-{plat}-") as tmp:
            d = Path(tmp)
            t0 = time.monotonic()
            steps = opts.only or [*STEPS, "soak"]
            for name, step in STEPS.items():
                if name in steps:
                    (d / name).mkdir()
                    step(plat, d / name)
            if "soak" in steps and opts.soak_runs > 0:
                soak(plat, opts.soak_runs, opts.seed)
            print(f"{plat}: {time.monotonic() - t0:.0f} s", flush=True)
    print(f"tests/cross/test.py: {len(FAILURES)} failure(s)")
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
