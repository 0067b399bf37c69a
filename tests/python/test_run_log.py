"""flexjoint-run's CSV log opens in every CSV reader at its defaults, for every way a run
ends, and its summary file (``LOG.summary.json`` beside it) holds the stop record.

Four runs, one of each kind of log:

- completed: the emulated joint, ``--fast``, 2 s (2000 periods), exit 0;
- tripped: the same with ``--max-current 0.3`` A, a safety trip on the current limit in
  the first periods, exit 3 (the tripping period is the CSV's last row, ``stop`` = 1);
- signalled: a real-time emulated run stopped by SIGINT after about 1 s, exit 130;
- DANGER: the HIL backend against the mock ``libhil.so`` with every zero write of the
  stop failing (``MOCK_HIL_FAIL_ZERO=always``): 0.5 s, then 5 failed zero writes, the
  watchdog left armed, exit 3.

Each CSV is read with ``pandas.read_csv``, ``numpy.genfromtxt(names=True,
delimiter=',')``, ``polars.read_csv`` and ``csv.DictReader``, all at their defaults: every
column numeric, as many rows as the run ran periods. (The log of the runner before the
summary file ended with a ``# stop: ...`` line: pandas read ``t`` as text and
DictReader gave a row of None.) The runner under test is ``$FLEXJOINT_RUN`` if set, else
``target/release/flexjoint-run`` (built here with the mock, ``cargo build --release -p
flexjoint-run -p mock-hil``).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl
import pytest

from conftest import REPO

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
KINDS = ["completed", "tripped", "signalled", "danger"]
PERIOD = 1e-3
# the loop of a real-time run on a shared machine: skip its stalls instead of tripping
NO_STALL_TRIPS = ["--no-rt", "--max-skip", "1000000", "--max-overruns", "1000000"]


@pytest.fixture(scope="module")
def binaries() -> tuple[Path, Path]:
    """(the runner, the mock libhil.so)."""
    if os.environ.get("FLEXJOINT_RUN"):
        exe = Path(os.environ["FLEXJOINT_RUN"])
    else:
        subprocess.run(
            ["cargo", "build", "--release", "--quiet", "-p", "flexjoint-run", "-p", "mock-hil"],
            cwd=REPO, check=True, timeout=3600,
        )
        exe = TARGET / "release" / "flexjoint-run"
    lib = TARGET / "release" / "libhil.so"
    assert exe.is_file(), exe
    assert lib.is_file(), lib
    return exe, lib


def run(kind: str, exe: Path, lib: Path, fmu: Path, d: Path) -> tuple[int, Path, str]:
    """Run one kind of log into ``d/<kind>.csv``: (exit code, the log, the output)."""
    log = d / f"{kind}.csv"
    cmd = [str(exe), "--fmu", str(fmu), "--log", str(log), "--quiet"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOCK_HIL_")}
    if kind == "completed":
        cmd += ["--fast", "--duration", "2"]
    elif kind == "tripped":
        cmd += ["--fast", "--duration", "2", "--max-current", "0.3"]
    elif kind == "signalled":
        cmd += ["--duration", "60", *NO_STALL_TRIPS]
    elif kind == "danger":
        cmd += ["--backend", "hil", "--volts-per-amp", "1.0", "--hil-lib", str(lib),
                "--duration", "0.5", *NO_STALL_TRIPS]
        env.update(MOCK_HIL_FAIL_ZERO="always", MOCK_HIL_STATE=str(d / "state.txt"))
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    if kind == "signalled":
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    return p.returncode, log, out + err


@pytest.fixture(scope="module")
def logs(binaries, controller_fmu, tmp_path_factory) -> dict[str, tuple[int, Path, str]]:
    d = tmp_path_factory.mktemp("run-logs")
    exe, lib = binaries
    return {k: run(k, exe, lib, controller_fmu, d) for k in KINDS}


def sidecar(log: Path) -> dict:
    """The summary file beside the log."""
    path = log.with_suffix(".summary.json")
    assert path.is_file(), f"no summary file {path.name} beside {log.name}"
    return json.loads(path.read_text())


def periods_run(s: dict) -> int:
    """The periods the run ran (every one logged: --log-every 1): those completed, and a
    safety trip's tripping period, which did not complete unless the trip was an
    overrun (the only trip that completes its period)."""
    stop, summary = s["stop"], s["summary"]
    tripped_in_period = stop["kind"] == "trip" and "consecutive overruns" not in stop["reason"]
    return summary["periods"] + int(tripped_in_period)


@pytest.mark.parametrize("kind", KINDS)
def test_the_stop_record(kind, logs):
    code, log, text = logs[kind]
    s = sidecar(log)
    stop, summary = s["stop"], s["summary"]
    assert s["format"] == "flexjoint-run summary" and s["version"] == 1
    assert s["log"] == log.name
    assert stop["exit_code"] == code, text
    assert summary is not None and summary["periods"] > 0, s
    header = log.read_text().splitlines()[0].split(",")
    assert [c["name"] for c in s["columns"]] == header
    units = {c["name"]: c["unit"] for c in s["columns"]}
    # from the FMU's modelDescription.xml (and the runner's own for t and the timings)
    assert (units["t"], units["y"], units["u"], units["e_hat[1]"], units["late_ns"]) == (
        "s", "rad", "A", "A", "ns")
    assert units["sigma"] is None and units["stop"] is None
    if kind == "completed":
        assert code == 0, text
        assert stop["kind"] == "completed" and stop["reason"] == "completed"
        assert stop["period"] == 2000 and stop["t_s"] == pytest.approx(2.0)
        assert stop["output_zeroed"] and stop["outcome"] == "zeroed" and not stop["danger"]
        assert stop["text"] == "completed; output zeroed (1 write(s))"
        assert summary["periods"] == 2000 and summary["timing"] is None  # --fast
    elif kind == "tripped":
        assert code == 3, text
        assert stop["kind"] == "trip"
        assert stop["reason"].startswith("SAFETY TRIP: current limit: |u| = "), stop
        assert f"(period {stop['period']})" in stop["reason"], stop
        assert stop["output_zeroed"] and stop["outcome"] == "zeroed"
        assert summary["periods"] == stop["period"]  # the tripping period did not complete
    elif kind == "signalled":
        assert code == 130, text
        assert stop["kind"] == "signal" and stop["signal"] == int(signal.SIGINT)
        assert stop["reason"] == "SIGINT (signal 2)"
        assert stop["output_zeroed"] and stop["outcome"] == "zeroed"
        # the signal came after about 1 s: the loop had run for a while, not to its end
        assert 100 < stop["period"] < 30000, stop
        assert summary["timing"]["wake_up_latency_us"]["p50"] >= 0
    elif kind == "danger":
        assert code == 3, text
        assert "DANGER: the output could NOT be zeroed (5 attempts)" in text, text
        assert stop["kind"] == "completed" and stop["period"] == 500
        assert not stop["output_zeroed"] and stop["zero_writes"] == 5
        assert len(stop["zero_write_errors"]) == 5, stop
        assert stop["outcome"] == "watchdog_armed" and stop["danger"]
        assert stop["text"].endswith("watchdog left armed with its 0 V expiration state")
        mock = dict(kv.split("=", 1) for kv in (log.parent / "state.txt").read_text().split())
        assert (mock["watchdog"], mock["expiration_v"], mock["open"]) == ("armed", "0", "1")
        assert summary["periods"] + summary["skipped_periods"] == 500


@pytest.mark.parametrize("kind", KINDS)
def test_every_csv_reader_opens_the_log(kind, logs):
    code, log, text = logs[kind]
    header = log.read_text().splitlines()[0].split(",")

    # every column numeric, for every reader at its defaults
    df = pd.read_csv(log)
    assert list(df.columns) == header
    text_cols = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    assert not text_cols, f"pandas read {text_cols} as {[str(df[c].dtype) for c in text_cols]}"
    assert df["t"].dtype == np.float64
    a = np.genfromtxt(log, names=True, delimiter=",")
    assert len(a.dtype.names) == len(header)
    assert all(a.dtype[f].kind == "f" for f in a.dtype.names)
    # the same numbers as pandas (genfromtxt turns what it cannot parse into NaN)
    np.testing.assert_array_equal(
        np.column_stack([a[f] for f in a.dtype.names]), df.to_numpy(dtype=float))
    p = pl.read_csv(log)
    assert p.columns == header
    text_cols = [c for c, t in p.schema.items() if not t.is_numeric()]
    assert not text_cols, f"polars read {text_cols} as {[p.schema[c] for c in text_cols]}"
    np.testing.assert_array_equal(p.to_numpy().astype(float), df.to_numpy(dtype=float))
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        assert None not in r and None not in r.values(), r
        [float(v) for v in r.values()]

    # one row per period run, as the summary file counts them
    s = sidecar(log)
    n = periods_run(s)
    assert s["rows"] == n, s
    assert len(df) == a.shape[0] == p.height == len(rows) == n
    np.testing.assert_allclose(df["t"].diff().dropna().min(), PERIOD, rtol=1e-9)
    assert df["stop"].tolist() == [0] * (n - 1) + [int(s["stop"]["kind"] == "trip")]
