#!/usr/bin/env python3
"""Fault soak of flexjoint-run against the mock HIL, through the real dlopen backend.

Every run is a real-time run (1 kHz, wall-clock deadlines) of `flexjoint-run --backend
hil --hil-lib <mock libhil.so>` with exactly one fault, of a kind drawn at random (in
shuffled rounds, so every kind comes up equally often) at a random period:

  read / write / reload   the N-th hil_read_encoder / hil_write_analog / hil_watchdog_reload fails
  zero_once / zero_always the stop's zero write fails once / every time
  stall                   one hil_read_encoder call stalls 1-100 ms
  sigint / sigterm / sighup / sigquit   the signal, sent once the loop has run N periods
  stdout_closed           stdout and stderr closed by the reader once the loop has run N periods
  encoder_jump            the link encoder jumps by a random angle at the N-th read
  nan                     the FMU's u replaced by NaN at sample N

Checked for every run, from the mock's final hardware state (MOCK_HIL_STATE), its call
record (MOCK_HIL_RECORD), the CSV log, its summary file (LOG.summary.json, whose `stop`
record says how the run stopped) and the exit code:

  safe       the output zeroed by a successful write (last analog value 0 V, card closed),
             or the watchdog still armed (or expired) with a 0 V expiration state;
             a run that is neither is "energized and unguarded";
  log        the CSV holds the header and numeric rows only, as many as the summary
             file counts; a safety trip's last row is the tripping period (column
             stop = 1) and the stop record names it (`period`);
  record     the stop record's `outcome` (zeroed, watchdog_armed, watchdog_expired,
             unguarded) is what the card's final state shows;
  exit code  the documented one for how the run stopped (runner/README.md): 0 completed,
             3 safety trip or output not zeroed, 128 + signal number; and the one the
             stop record names;
  fault      the stop matches the fault (e.g. a read error trips with the injected
             failure, zero_always leaves the watchdog armed, SIGHUP exits 129).

On Windows (`--platform windows`, under wine: `--wrap tests/cross/wine-run`) the four signals are
replaced by the console control events ctrl_c, ctrl_break, close, logoff and shutdown,
delivered as Windows does through the runner's --inject-console-event test hook (wine 8.0
does not pass GenerateConsoleCtrlEvent on to another process); their exit codes are the
Linux signal each stands for (runner/README.md). `--platform aarch64` runs the Linux
kinds (the signals go to the qemu-aarch64 process, which forwards them).

Usage: tests/soak_runner.py [--runs N] [--seed S] [--jobs J] [--runner BIN] [--hil-lib SO]
       [--fmu FMU] [--keep DIR] [--platform linux|windows|aarch64] [--wrap "CMD ARGS"]
Prints the counts (runs, faults by kind, outcomes, violations) and exits 1 on any violation.
Only the Python standard library is used.
"""

import argparse
import concurrent.futures as cf
import json
import os
import random
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KINDS = [
    "read", "write", "reload", "zero_once", "zero_always", "stall",
    "sigint", "sigterm", "sighup", "sigquit", "stdout_closed", "encoder_jump", "nan",
]
SIGNALS = {"sigint": signal.SIGINT, "sigterm": signal.SIGTERM,
           "sighup": signal.SIGHUP, "sigquit": signal.SIGQUIT}
# Windows: the console control events instead of the signals (footer text, exit code)
WINDOWS_EVENTS = {"ctrl_c": ("Ctrl-C (CTRL_C_EVENT)", 130),
                  "ctrl_break": ("Ctrl-Break (CTRL_BREAK_EVENT)", 131),
                  "close": ("console closed (CTRL_CLOSE_EVENT)", 129),
                  "logoff": ("logoff (CTRL_LOGOFF_EVENT)", 143),
                  "shutdown": ("shutdown (CTRL_SHUTDOWN_EVENT)", 143)}
WINDOWS_KINDS = [k for k in KINDS if k not in SIGNALS] + list(WINDOWS_EVENTS)
DURATION = 0.5  # s of loop per run (500 periods)
ZERO_WRITE_ATTEMPTS = 5


def first_existing(*paths):
    for p in paths:
        if p.exists():
            return p
    return paths[0]


def state(path):
    try:
        text = path.read_text()
    except OSError:
        return {}
    return dict(kv.split("=", 1) for kv in text.split() if "=" in kv)


def record(path):
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return []
    calls = []
    for line in lines:
        head, sep, res = line.rpartition(" -> ")
        if not sep:
            continue
        name, _, args = head.partition(" ")
        calls.append((name, args, res.strip()))
    return calls


def reloads(path):
    try:
        return path.read_text().count("hil_watchdog_reload ")
    except OSError:
        return 0


def plan(rng, kind):
    """The fault's arguments, environment and action for one run."""
    n = rng.randint(20, 400)  # the period the fault hits
    args, env, action = [], {}, None
    if kind == "read":
        env["MOCK_HIL_FAIL"] = f"hil_read_encoder@{n}"
    elif kind == "write":
        env["MOCK_HIL_FAIL"] = f"hil_write_analog@{n + 1}"  # the start sequence writes once
    elif kind == "reload":
        env["MOCK_HIL_FAIL"] = f"hil_watchdog_reload@{n}"
    elif kind == "zero_once":
        env["MOCK_HIL_FAIL_ZERO"] = "once"
    elif kind == "zero_always":
        env["MOCK_HIL_FAIL_ZERO"] = "always"
    elif kind == "stall":
        env["MOCK_HIL_STALL"] = f"hil_read_encoder@{n}:{rng.randint(1000, 100000)}"
    elif kind in SIGNALS:
        action = ("signal", n, SIGNALS[kind])
    elif kind in WINDOWS_EVENTS:
        # seconds after the handler is installed (the loop starts after the FMU loads)
        ev = kind.replace("_", "-")
        args += ["--inject-console-event", f"{ev}@{rng.uniform(0.3, 1.5):.3f}"]
        action = ("injected", n, None)
    elif kind == "stdout_closed":
        action = ("close", n, None)
    elif kind == "encoder_jump":
        rad = rng.choice([-1, 1]) * rng.uniform(0.05, 3.0)
        env["MOCK_HIL_LINK_BIAS"] = f"{n}:{rad:.4f}"
    elif kind == "nan":
        args += ["--inject-fmu-nan-at", str(n)]
    return n, args, env, action


def documented_code(stop):
    """The exit code runner/README.md documents for the stop the stop record names."""
    if not stop:
        return None
    if not stop["output_zeroed"]:
        return 3
    kind = stop["kind"]
    if kind == "signal":
        # Windows: the console control event's code (runner/README.md, "Platforms")
        for text, code in WINDOWS_EVENTS.values():
            if stop["text"].startswith(text):
                return code
        return 128 + stop["signal"]
    if kind == "trip":
        return 3
    if kind == "completed":
        return 0 if not stop["stop_errors"] else 1
    if kind == "error":
        return 1
    return None


def card_safety(st, calls):
    """(zeroed, guarded) from the mock's final state and call record: zeroed by a
    successful write (the last analog value 0 V) and closed; the watchdog guarding at
    0 V (armed or expired with a 0 V expiration state). Neither is energized and
    unguarded."""
    writes = [c for c in calls if c[0] == "hil_write_analog" and c[2] == "0"]
    zeroed = (st.get("output_v") == "0" and st.get("closed") == "1"
              and bool(writes) and writes[-1][1].endswith("v=0"))
    guarded = st.get("watchdog") in ("armed", "expired") and st.get("expiration_v") == "0"
    return zeroed, guarded


def summary_file(log):
    """The run's summary file beside the log (LOG.summary.json), or None."""
    try:
        return json.loads(log.with_suffix(".summary.json").read_text())
    except (OSError, ValueError):
        return None


def numeric_rows(lines):
    """The CSV's data rows as floats; None if a line is not all numbers."""
    rows = []
    for line in lines:
        try:
            rows.append([float(v) for v in line.split(",")])
        except ValueError:
            return None
    return rows


def one_run(i, kind, seed, opts):
    rng = random.Random(seed)
    n, args, env_extra, action = plan(rng, kind)
    d = Path(tempfile.mkdtemp(prefix=f"soak-{i:04d}-{kind}-", dir=opts.workdir))
    rec, st_path, log = d / "record.txt", d / "state.txt", d / "log.csv"
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOCK_HIL_")}
    env.update(MOCK_HIL_RECORD=str(rec), MOCK_HIL_STATE=str(st_path), **env_extra)
    duration = opts.duration if action is None else 30.0  # a signal or the closed pipe comes first
    if action and action[0] == "close":
        duration = opts.duration  # the run goes on to its end with stdout gone
    cmd = [*opts.wrap, str(opts.runner), "--fmu", str(opts.fmu), "--backend", "hil",
           "--volts-per-amp", "1.0", "--hil-lib", str(opts.hil_lib), "--log", str(log),
           "--duration", str(duration), "--max-overruns", "1000", "--max-skip", str(opts.max_skip),
           *args]
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env)
    out = err = b""
    if action and action[0] != "injected":
        t0 = time.monotonic()
        while reloads(rec) < action[1] and p.poll() is None and time.monotonic() - t0 < 60:
            time.sleep(0.003)
        if action[0] == "signal":
            p.send_signal(action[2])
        else:
            p.stdout.close()
            p.stderr.close()
    try:
        if action and action[0] == "close":
            code = p.wait(timeout=120)
        else:
            out, err = p.communicate(timeout=120)
            code = p.returncode
    except subprocess.TimeoutExpired:
        p.kill()
        code = p.wait()
    text = out.decode(errors="replace") + err.decode(errors="replace")

    problems = []
    st = state(st_path)
    calls = record(rec)
    zeroed, guarded = card_safety(st, calls)
    unsafe = not (zeroed or guarded)
    if unsafe:
        problems.append(f"energized and unguarded: {st}")
    # the log: plain CSV, its stop record beside it, a trip's tripping period last
    try:
        lines = log.read_text().splitlines()
    except OSError:
        lines = []
    header = lines[0].split(",") if lines else []
    rows = numeric_rows(lines[1:])
    summary = summary_file(log)
    stop = summary["stop"] if summary else None
    foot = stop["text"] if stop else ""  # the stop in one line, e.g. "completed; output zeroed (1 write(s))"
    if rows is None or any(len(r) != len(header) for r in rows):
        problems.append("a CSV row that is not all numbers, one per column")
    if not stop:
        problems.append(f"no summary file {log.with_suffix('.summary.json').name} beside the log")
    elif rows is not None and summary["rows"] != len(rows):
        problems.append(f"the summary file counts {summary['rows']} rows, the CSV has {len(rows)}")
    if stop and stop["kind"] == "trip":
        if ("stop" not in header or not rows or rows[-1][header.index("stop")] != 1
                or rows[-1][header.index("t")] != stop["period"] * 1e-3):  # t = k h, as the runner computes it
            problems.append("the tripping period is not the log's last row")
    # what the stop record says holds the output at 0 is what the card shows
    if stop and ((stop["outcome"] == "zeroed") != zeroed
                 or (stop["outcome"] in ("watchdog_armed", "watchdog_expired") and not guarded)
                 or stop["outcome"] == "unguarded"):
        problems.append(f"the stop record's outcome {stop['outcome']!r} is not the card's state {st}")
    doc = documented_code(stop)
    if doc is None or code != doc or stop["exit_code"] != code:
        problems.append(f"exit code {code}, documented {doc} for {foot!r}")
    # the stop matches the fault
    expired = any(c[0] == "watchdog_expired" for c in calls) or st.get("watchdog") == "expired"
    expect = {
        "read": lambda: "SAFETY TRIP: I/O error" in foot and "hil_read_encoder" in foot,
        "write": lambda: "SAFETY TRIP: I/O error" in foot and "hil_write_analog" in foot,
        "reload": lambda: "SAFETY TRIP: I/O error" in foot and "hil_watchdog_reload" in foot,
        "zero_once": lambda: "completed; output zeroed (2 write(s))" in foot,
        # (under wine or qemu the five zero writes 2 ms apart can take longer than the
        # 0.1 s watchdog timeout, which then expires at 0 V: guarded all the same)
        "zero_always": lambda: "watchdog left armed" in foot and code == 3
        and stop["zero_writes"] == ZERO_WRITE_ATTEMPTS and st.get("open") == "1"
        and ((stop["outcome"] == "watchdog_armed" and st.get("watchdog") == "armed")
             or (opts.platform != "linux" and stop["outcome"] == "watchdog_expired"
                 and st.get("watchdog") == "expired")),
        # a stall of up to --max-skip 2 periods is skipped, a longer one trips (and one
        # longer than the 0.1 s watchdog timeout expires the watchdog)
        "stall": lambda: "completed; output zeroed" in foot
        or ("SAFETY TRIP: stall:" in foot and code == 3)
        or (expired and "SAFETY TRIP" in foot and code == 3),
        "stdout_closed": lambda: "completed; output zeroed" in foot and code == 0,
        "encoder_jump": lambda: "completed" in foot or "SAFETY TRIP" in foot,
        "nan": lambda: "SAFETY TRIP: non-finite control" in foot,
    }
    for name, sig in SIGNALS.items():
        expect[name] = (lambda sig=sig, name=name:
                        foot.startswith(f"{name.upper()} (signal {int(sig)})")
                        and stop["kind"] == "signal" and stop["signal"] == int(sig)
                        and code == 128 + int(sig))
    for name, (text, ev_code) in WINDOWS_EVENTS.items():
        expect[name] = (lambda text=text, ev_code=ev_code:
                        foot.startswith(text) and stop["kind"] == "signal"
                        and code == ev_code)
    # a stall of the shared machine itself is a legitimate safety stop in any run: more
    # than --max-skip periods trip the loop, and more than the 0.1 s watchdog timeout (but
    # fewer periods) expires the mock card's watchdog, whose next call then fails (seen
    # under qemu on the loaded 2-core machine, a SIGINT run). Counted apart
    # ("machine-stall"), such a run still has to be safe, guarded and logged.
    watchdog_stall = (expired and "SAFETY TRIP: I/O error" in foot
                      and "the watchdog has expired" in foot and guarded)
    machine_stall = kind != "stall" and ("SAFETY TRIP: stall:" in foot or watchdog_stall)
    if stop and not machine_stall and not expect[kind]():
        problems.append(f"the stop does not match the fault: {foot!r}, exit {code}")
    outcome = ("energized-unguarded" if unsafe else
               "zeroed" if zeroed else
               "watchdog-expired" if st.get("watchdog") == "expired" else "left-to-watchdog")
    if problems and opts.keep:
        (d / "output.txt").write_text(" ".join(cmd) + "\n" + str(env_extra) + "\n" + text)
    else:
        shutil.rmtree(d, ignore_errors=True)
    return dict(i=i, kind=kind, n=n, env=env_extra, code=code, foot=foot, outcome=outcome,
                machine_stall=machine_stall,
                unsafe=unsafe, problems=problems, dir=str(d))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=520)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    tgt = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    ap.add_argument("--runner", type=Path, default=first_existing(
        tgt / "release/flexjoint-run", tgt / "debug/flexjoint-run"))
    ap.add_argument("--hil-lib", type=Path, default=first_existing(
        tgt / "release/libhil.so", tgt / "debug/libhil.so"))
    ap.add_argument("--fmu", type=Path, default=tgt / "fmu/UdeSmcController.fmu")
    ap.add_argument("--keep", action="store_true", help="keep the files of failed runs")
    ap.add_argument("--platform", choices=["linux", "windows", "aarch64"], default="linux",
                    help="windows: the console control events instead of the signals")
    ap.add_argument("--duration", type=float, default=DURATION,
                    help="s of loop per run (under wine or qemu many periods are skipped: "
                    "longer, so that the N-th read of a fault still comes)")
    ap.add_argument("--max-skip", type=int, default=2,
                    help="the runs' --max-skip (under wine or qemu the loop wakes tens of ms late)")
    ap.add_argument("--wrap", default="", help="run the runner through this command "
                    "(wine64; qemu-aarch64 -L /usr/aarch64-linux-gnu)")
    opts = ap.parse_args()
    opts.wrap = shlex.split(opts.wrap)
    kind_list = WINDOWS_KINDS if opts.platform == "windows" else KINDS
    for p in (opts.runner, opts.hil_lib, opts.fmu):
        if not p.exists():
            sys.exit(f"soak: {p} missing (cargo build --release -p flexjoint-run -p mock-hil; "
                     "cargo run --release -p fmu-build)")
    opts.workdir = tempfile.mkdtemp(prefix="flexjoint-soak-")
    rng = random.Random(opts.seed)
    kinds = []
    while len(kinds) < opts.runs:
        block = kind_list[:]
        rng.shuffle(block)
        kinds += block
    jobs = [(i, kinds[i], rng.getrandbits(32)) for i in range(opts.runs)]
    t0 = time.monotonic()
    results = []
    with cf.ThreadPoolExecutor(max_workers=opts.jobs) as ex:
        for r in ex.map(lambda j: one_run(*j, opts), jobs):
            results.append(r)
            if r["problems"]:
                print(f"run {r['i']} {r['kind']} {r['env']}: " + "; ".join(r["problems"])
                      + (f" (kept {r['dir']})" if opts.keep else ""), flush=True)
    wall = time.monotonic() - t0
    by_kind = Counter(r["kind"] for r in results)
    outcomes = Counter(r["outcome"] for r in results)
    codes = Counter(r["code"] for r in results)
    bad = [r for r in results if r["problems"]]
    unsafe = sum(r["unsafe"] for r in results)
    print(f"soak: {len(results)} runs in {wall:.0f} s (seed {opts.seed}, {opts.jobs} jobs)")
    print("faults by kind: " + ", ".join(f"{k} {by_kind[k]}" for k in kind_list))
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))
    print("exit codes: " + ", ".join(f"{k}: {v}" for k, v in sorted(codes.items())))
    for k in kind_list:
        rs = [r for r in results if r["kind"] == k]
        oc = Counter(r["outcome"] for r in rs)
        ec = Counter(r["code"] for r in rs)
        print(f"  {k:13s} {len(rs):4d} runs; " + ", ".join(f"{o} {v}" for o, v in sorted(oc.items()))
              + "; exit " + ", ".join(f"{c}: {v}" for c, v in sorted(ec.items())))
    print(f"energized-and-unguarded exits: {unsafe}")
    print("runs stopped by a stall of the machine itself (> --max-skip periods, or the "
          "watchdog expired by one; not the injected fault): "
          f"{sum(r['machine_stall'] for r in results)}")
    print(f"runs with any violation (safety, log, stop record, exit code, fault match): {len(bad)}")
    shutil.rmtree(opts.workdir, ignore_errors=True) if not opts.keep else None
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
