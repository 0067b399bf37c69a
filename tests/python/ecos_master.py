"""Ecos (PyPI ``ecospy``) as a third co-simulation master for the udesmc FMUs, run in
a child Python process.

Why a child process: ecospy 0.7.2 loads FMI 3.0 FMUs with fmi4c, whose modelDescription
parser frees a Clock variable's ``intervalVariability`` string at once and again when
the FMU is unloaded, so glibc aborts the process ("double free or corruption") when
Ecos unloads the FMI 3.0 controller (fmi4c_freeFmu, called when the simulation
structure, which owns the loaded FMUs, is destroyed; README, importer table; the FMUs
without a Clock are fine). The child therefore writes
its results to a file, complete and on disk, *before* it frees anything, and reports
on stdout each stage it has passed; the parent (:func:`run_ecos`) tells "results
complete, then died at unload" from "died before the results" by those stages, the
result file and the exit status.

The system is given as in :mod:`cosim` (slaves, connections ``"slave.var"``,
parameters, exogenous inputs, names to log), with the same time base: the step ``h``
must be a whole number of nanoseconds, an input that is a function of time is evaluated
at ``t_k = (k * h_ns) / 1e9`` (in the parent, so the child needs no code from the
caller) and written before the step from ``t_k``, and a logged value is read after each
step. Ecos names a variable ``slave::var``; the result uses :mod:`cosim`'s ``slave.var``.
Ecos is told only about Real connections (the udesmc loop has no others).

Stages printed by the child, one a line, in this order:
``loaded``, ``initialized``, ``stepped``, ``results written``, ``terminated``,
``simulation freed``, ``structure freed``, ``exiting``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

STAGES = [
    "loaded",
    "initialized",
    "stepped",
    "results written",
    "terminated",
    "simulation freed",
    "structure freed",
    "exiting",
]


@dataclass
class EcosRun:
    """What the child process did: its results (``None`` if it wrote none), the stages
    it reported, its exit status (negative: killed by that signal) and its stderr."""

    results: dict[str, np.ndarray] | None
    stages: list[str]
    returncode: int
    stderr: str

    def describe(self) -> str:
        return (f"ecos child: exit status {self.returncode}, stages {self.stages}, "
                f"results {'written' if self.results is not None else 'missing'}; "
                f"stderr:\n{self.stderr[-2000:]}")


def run_ecos(
    slaves: Mapping[str, str],
    connections: Sequence[tuple[str, str]],
    *,
    timeout: float = 120.0,
    **system,
) -> EcosRun:
    """Runs the system in Ecos in a child process (see the module docstring); the
    keyword arguments (``h``, ``t_end``, ``parameters``, ``inputs``, ``log``) are
    :func:`child_spec`'s, as :func:`cosim.closed_loop` passes them."""
    spec = child_spec(slaves, connections, **system)
    with tempfile.TemporaryDirectory(prefix="udesmc-ecos-") as tmp:
        spec_path = Path(tmp) / "spec.json"
        out_path = Path(tmp) / "results.npz"
        spec_path.write_text(json.dumps(spec))
        # Ecos unpacks each FMU below $TMPDIR and removes it at unload; the FMI 3.0
        # run dies before that, so the child's TMPDIR is one this function removes.
        child_tmp = Path(tmp) / "tmp"
        child_tmp.mkdir()
        p = subprocess.run(
            [sys.executable, __file__, str(spec_path), str(out_path)],
            capture_output=True, text=True, timeout=timeout,
            env=dict(os.environ, TMPDIR=str(child_tmp)),
        )
        results = None
        if out_path.is_file():
            with np.load(out_path) as z:
                results = {k: z[k] for k in z.files}
    stages = [line for line in p.stdout.splitlines() if line in STAGES]
    return EcosRun(results, stages, p.returncode, p.stderr)


def child_spec(
    slaves: Mapping[str, str],
    connections: Sequence[tuple[str, str]],
    *,
    h: float,
    t_end: float,
    parameters: Mapping[str, object] | None = None,
    inputs: Mapping[str, object] | None = None,
    log: Sequence[str],
) -> dict:
    """The child's job as plain JSON data: names resolved and checked against the
    modelDescriptions (by :mod:`cosim`), time-varying inputs tabulated at t_k."""
    import cosim
    from fmpy import read_model_description

    versions = {read_model_description(str(p)).fmiVersion[0] for p in slaves.values()}
    if len(versions) != 1:
        raise ValueError(f"mixed FMI versions {sorted(versions)}: name resolution is per version")
    resolver = cosim._System3 if versions == {"3"} else cosim._System
    system = resolver(slaves, connections, parameters, inputs, log)
    for s, var in system.log + [target for _, target in system.connections]:
        if getattr(var, "size", 1) != 1:
            raise ValueError(f"{s}.{var.name}: an element of an FMI 3.0 array (not via ecospy here)")
    h_ns = cosim._step_ns(h)
    n = cosim._steps(h_ns, t_end)
    times = [(k * h_ns) / 1e9 for k in range(n)]
    return {
        "slaves": {s: str(p) for s, p in system.paths.items()},
        "connections": [[f"{a}.{va.name}", f"{b}.{vb.name}"]
                        for (a, va), (b, vb) in system.connections],
        "h": h_ns / 1e9,
        "steps": n,
        "parameters": [[s, v.name, v.type, value] for (s, v), value in system.parameters.items()],
        # a constant input is set with the parameters, before initialization; one that
        # varies in time as a list of its values at t_0 .. t_{n-1}
        "inputs": [[s, v.name, v.type, [float(value(t)) for t in times] if callable(value) else value]
                   for (s, v), value in system.inputs.items()],
        "log": list(system.log_names),
    }


def _identifier(qualified: str) -> str:
    slave, _, name = qualified.partition(".")
    return f"{slave}::{name}"


def _typed(type_: str, value):
    """The Python type ecospy's parameter set dispatches on, from the FMI type."""
    if type_ in ("Real", "Float64"):
        return float(value)
    if type_ in ("Integer", "Int32"):
        return int(value)
    if type_ == "Boolean":
        return bool(value)
    return str(value)


def _stage(name: str) -> None:
    print(name, flush=True)


def _child(spec_path: str, out_path: str) -> None:
    """The master loop in the child process (``python ecos_master.py SPEC OUT``)."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    spec = json.loads(Path(spec_path).read_text())
    structure = EcosSimulationStructure()
    for s, path in spec["slaves"].items():
        structure.add_model(s, path)
    for a, b in spec["connections"]:
        structure.make_real_connection(_identifier(a), _identifier(b))
    initial = {f"{s}::{name}": _typed(t, v) for s, name, t, v in spec["parameters"]}
    varying = []
    for s, name, t, v in spec["inputs"]:
        if isinstance(v, list):
            if t not in ("Real", "Float64"):
                raise ValueError(f"{s}.{name}: only Real inputs may vary in time")
            varying.append((f"{s}::{name}", v))
            v = v[0]
        initial[f"{s}::{name}"] = _typed(t, v)
    if initial and not structure.add_parameter_set("initial", initial):
        raise RuntimeError("ecos refused the parameter set")
    sim = EcosSimulation(structure=structure, step_size=spec["h"])
    _stage("loaded")
    if not sim.init(parameter_set="initial" if initial else None):
        raise RuntimeError("ecos could not initialize the simulation")
    _stage("initialized")

    n = spec["steps"]
    names = spec["log"]
    ids = [_identifier(k) for k in names]
    out = np.empty((n, len(ids)))
    times = np.empty(n)
    for k in range(n):
        for ident, values in varying:
            sim.set_real(ident, values[k])
        times[k] = sim.step(1)
        out[k] = [sim.get_real(i) for i in ids]
    _stage("stepped")

    # The results on disk before anything is freed: written to a temporary name,
    # synced, then renamed, so a file at out_path is always complete.
    tmp = out_path + ".partial"
    with open(tmp, "wb") as f:
        np.savez(f, time=times, **{name: out[:, j] for j, name in enumerate(names)})
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, out_path)
    _stage("results written")

    sim.terminate()
    _stage("terminated")
    sim.free()  # the instances (fmi3FreeInstance)
    _stage("simulation freed")
    structure.free()  # the loaded FMUs (fmi4c_freeFmu): where 0.7.2 aborts on FMI 3.0
    _stage("structure freed")
    _stage("exiting")


if __name__ == "__main__":
    # the child: ecos_master.py SPEC OUT (sys.path[0] is this directory, so cosim is
    # importable, though the child does not need it)
    if len(sys.argv) != 3:
        sys.exit("usage: ecos_master.py SPEC.json OUT.npz")
    _child(sys.argv[1], sys.argv[2])
