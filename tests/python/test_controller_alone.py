"""UdeSmcController.fmu simulated alone with fmpy.simulate_fmu."""

from __future__ import annotations

import numpy as np
from fmpy import read_model_description, simulate_fmu


def names(fmu, causality):
    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == causality and v.type == "Real"]


def step_size(fmu) -> float:
    de = read_model_description(str(fmu)).defaultExperiment
    return float(de.stepSize) if de is not None and de.stepSize else 1e-3


def run(fmu, values: dict[str, float], t_end: float = 2.0):
    inputs = names(fmu, "input")
    assert inputs, "the controller has no Real inputs"
    signal = np.array(
        [(0.0, *[values.get(n, 0.0) for n in inputs])],
        dtype=[("time", float)] + [(n, float) for n in inputs],
    )
    h = step_size(fmu)
    return simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        stop_time=t_end,
        step_size=h,
        output_interval=h,
        input=signal,
        output=names(fmu, "output"),
    )


def test_has_the_loop_signals(controller_fmu):
    inputs = names(controller_fmu, "input")
    outputs = names(controller_fmu, "output")
    assert any(n == "y" or n.startswith("y[") for n in inputs), inputs
    assert any(n == "u_m" or n.startswith("u_m[") for n in inputs), inputs
    assert any(n == "u" or n.startswith("u[") for n in outputs), outputs


def test_zero_measurement_and_reference_keep_u_finite(controller_fmu):
    r = run(controller_fmu, {})
    outputs = names(controller_fmu, "output")
    assert len(r) > 100
    for n in outputs:
        assert np.all(np.isfinite(r[n])), n


def test_constant_measurement_keeps_u_finite(controller_fmu):
    inputs = names(controller_fmu, "input")
    values = {n: 0.1 for n in inputs if n == "y" or n.startswith("y[")}
    r = run(controller_fmu, values)
    for n in names(controller_fmu, "output"):
        assert np.all(np.isfinite(r[n])), n
    u = [n for n in names(controller_fmu, "output") if n == "u" or n.startswith("u[")]
    # A nonzero measurement with a zero reference must make the controller act.
    assert any(np.any(r[n] != 0.0) for n in u)
