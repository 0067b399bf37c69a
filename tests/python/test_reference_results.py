"""Each built FMU alone reproduces the reference result stored next to its model.

The files (``<Model>_in.csv``, ``_ref.csv``, ``_ref.opt``) and how to regenerate them
are described in tests/python/reference.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv, read_ref_opt_file

import reference as ref
from conftest import fmu_path


@pytest.fixture(params=sorted(ref.MODELS))
def model(request) -> ref.Model:
    return ref.MODELS[request.param]


def test_stored_inputs_and_experiment_are_the_generators(model):
    stored = read_csv(model.file("_in.csv"))
    made = ref.input_signal(model)
    assert stored.dtype.names == made.dtype.names
    for n in made.dtype.names:
        np.testing.assert_array_equal(stored[n], made[n], err_msg=n)
    opts = read_ref_opt_file(model.file("_ref.opt"))
    assert (opts["StartTime"], opts["StopTime"], opts["StepSize"], opts["RelTol"]) == (
        ref.START, ref.STOP, ref.STEP, ref.REL_TOL)


def test_inputs_are_the_fmus_inputs_and_steps_fall_between_communication_points(model):
    md = read_model_description(str(fmu_path(model.identifier)))
    fmu_inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert sorted(model.inputs) == sorted(fmu_inputs)
    stored = read_csv(model.file("_in.csv"))
    for name, (kind, _) in model.inputs.items():
        if kind != "steps":
            continue
        ramps = np.flatnonzero(np.diff(stored[name]) != 0)
        assert len(ramps) > 0, name
        for k in ramps:
            t0, t1 = stored["time"][k], stored["time"][k + 1]
            # no communication point inside (t0, t1]: every sample is unambiguous
            assert np.floor(t0 / ref.STEP + 1e-9) == np.floor(t1 / ref.STEP - 1e-9), (name, t0, t1)


def test_fmu_reproduces_its_reference_result(model):
    fmu = fmu_path(model.identifier)
    result = ref.simulate(fmu, read_csv(model.file("_in.csv")))
    reference = read_csv(model.file("_ref.csv"))
    assert list(reference.dtype.names[1:]) == ref.outputs(fmu)
    problems = ref.compare(result, reference)
    assert not problems, "\n".join(problems) + (
        "\nif the change is intended: .venv/bin/python -m tests.python.reference, then review the diff")


def test_reference_is_not_trivial_and_stays_in_the_physical_range(model):
    reference = read_csv(model.file("_ref.csv"))
    assert len(reference) == round((ref.STOP - ref.START) / ref.OUTPUT_INTERVAL) + 1
    names = reference.dtype.names[1:]
    for n in names:
        assert np.all(np.isfinite(reference[n])), n
    moving = [n for n in names if np.ptp(reference[n]) > 0]
    assert len(moving) >= len(names) // 2, f"only {moving} change"
    if model.identifier == "UdeSmcController":
        # the command stays inside the configured current limit
        assert np.max(np.abs(reference["u"])) <= 0.94 + 1e-12


def test_comparison_detects_a_change(model):
    reference = read_csv(model.file("_ref.csv"))
    changed = reference.copy()
    name = reference.dtype.names[1]
    scale = max(1.0, float(np.max(np.abs(reference[name]))))
    changed[name][len(changed) // 2] += 10 * ref.REL_TOL * scale
    assert ref.compare(reference, reference) == []
    problems = ref.compare(changed, reference)
    assert len(problems) == 1 and problems[0].startswith(f"{name}:"), problems
    assert ref.compare(changed[:-1], reference)
