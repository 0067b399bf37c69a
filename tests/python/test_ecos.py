"""Ecos (PyPI ``ecospy``, a third master) runs both pairs of FMUs in closed loop.

Controller against plant with the standard wiring (``controller.y <- plant.y``,
``plant.u <- controller.u``), constant reference, time-varying plant disturbance, as in
test_masters.py's closed-loop test, 2 s at 1 ms. Each pair runs in its own child
process (ecos_master.py): ecospy 0.7.2 aborts the process when it unloads the FMI 3.0
controller (fmi4c's double free of a Clock's ``intervalVariability``; README, importer
table), after the results were written.

- the FMI 2.0 pair in Ecos gives fmpy's results (cosim.run_fmpy) bit for bit and exits
  cleanly. Ecos transfers the connections right after each step, before anything reads
  the outputs, so after the step to t_{k+1} the plant's input ``u`` already holds the
  command for the next step (fmpy's ``plant.u`` one step later), and ``dz4``, which
  depends directly on ``u``, is evaluated with it: those two are compared shifted /
  not at all;
- the FMI 3.0 pair in Ecos gives the FMI 2.0 pair's results in Ecos bit for bit, every
  logged signal;
- :func:`test_ecospy_still_aborts_at_the_fmi3_unload` pins the known state of the bug,
  and fails, saying what to update, once an ecospy release no longer has it.
"""

from __future__ import annotations

import importlib.metadata
import math
import signal

import numpy as np
import pytest
from fmpy import read_model_description

import cosim
import ecos_master
from conftest import CONTROLLER, PLANT, fmu3_path, fmu_path
from test_fmi3_closed_loop import assert_bit_identical

H = 1e-3
T_END = 2.0
STEPS = 2000
COMMON = dict(h=H, t_end=T_END, u_m=0.5, d=lambda t: 0.05 * math.sin(20 * t))


def log_names() -> list[str]:
    """Every Real output of both FMI 2.0 FMUs that is a scalar in FMI 3.0 too (ecospy
    addresses no array elements), and the current the plant was given."""
    names = []
    for role, model in (("controller", CONTROLLER), ("plant", PLANT)):
        scalar3 = {v.name for v in read_model_description(str(fmu3_path(model))).modelVariables
                   if not v.shape}
        names += [f"{role}.{n}" for n in cosim.real_outputs(str(fmu_path(model))) if n in scalar3]
    return names + ["plant.u"]


def ecos_run(controller, plant) -> ecos_master.EcosRun:
    return cosim.closed_loop(ecos_master.run_ecos, str(controller), str(plant),
                             log=log_names(), **COMMON)


@pytest.fixture(scope="module")
def fmi2_ecos() -> ecos_master.EcosRun:
    return ecos_run(fmu_path(CONTROLLER), fmu_path(PLANT))


@pytest.fixture(scope="module")
def fmi3_ecos() -> ecos_master.EcosRun:
    return ecos_run(fmu3_path(CONTROLLER), fmu3_path(PLANT))


@pytest.fixture(scope="module")
def fmpy_fmi2() -> dict[str, np.ndarray]:
    return cosim.closed_loop(cosim.run_fmpy, str(fmu_path(CONTROLLER)), str(fmu_path(PLANT)),
                             log=log_names(), **COMMON)


def complete_results(run: ecos_master.EcosRun) -> dict[str, np.ndarray]:
    """The run's results, checked to be all there: every logged signal, every step."""
    assert run.results is not None, run.describe()
    assert "results written" in run.stages, run.describe()
    res = run.results
    assert sorted(res) == sorted(["time"] + log_names()), run.describe()
    for k, v in res.items():
        assert v.shape == (STEPS,), k
        assert np.all(np.isfinite(v)), k
    # Ecos's own clock after each step: t_1 .. t_N
    np.testing.assert_allclose(res["time"], (np.arange(STEPS) + 1) * H, rtol=0, atol=1e-9)
    return res


def test_ecos_runs_the_fmi2_pair_as_fmpy_does_and_exits_cleanly(fmi2_ecos, fmpy_fmi2):
    res = complete_results(fmi2_ecos)
    assert fmi2_ecos.returncode == 0, fmi2_ecos.describe()
    assert fmi2_ecos.stages == ecos_master.STAGES, fmi2_ecos.describe()
    # the loop did something
    assert np.max(np.abs(res["controller.u"])) > 1e-3
    assert np.max(np.abs(res["plant.q_l"])) > 1e-3
    # connections transferred after the step: the plant holds the next step's command
    np.testing.assert_array_equal(res["plant.u"], res["controller.u"])
    assert_bit_identical({"time": fmpy_fmi2["time"][:-1], "plant.u": res["plant.u"][:-1]},
                         {"time": fmpy_fmi2["time"][:-1], "plant.u": fmpy_fmi2["plant.u"][1:]},
                         "Ecos plant.u against fmpy's one step later", min_signals=1)
    fed = {f"plant.{o}" for o, deps in cosim.direct_dependencies(str(fmu_path(PLANT))).items()
           if "u" in deps}
    assert fed == {"plant.dz4"}, fed
    same = {k: v for k, v in res.items() if k not in fed | {"plant.u", "time"}}
    assert len(same) == 8, sorted(same)
    assert_bit_identical(dict(same, time=fmpy_fmi2["time"]),
                         {k: fmpy_fmi2[k] for k in list(same) + ["time"]},
                         "Ecos FMI 2.0 pair against fmpy", min_signals=8)


def test_ecos_runs_the_fmi3_pair_bit_identical_to_the_fmi2_pair(fmi2_ecos, fmi3_ecos):
    want = complete_results(fmi2_ecos)
    got = complete_results(fmi3_ecos)
    assert_bit_identical(got, want, "Ecos: FMI 3.0 pair against FMI 2.0 pair", min_signals=10)


def test_ecospy_still_aborts_at_the_fmi3_unload(fmi3_ecos):
    """The known state of ecospy 0.7.2 (fmi4c inside it): the FMI 3.0 run's results are
    complete, the process dies by SIGABRT in glibc's double-free check when Ecos frees
    the simulation (unloads the FMUs), not before."""
    run = fmi3_ecos
    version = importlib.metadata.version("ecospy")
    if run.returncode == 0 and run.stages == ecos_master.STAGES:
        pytest.fail(
            f"ecospy {version} no longer aborts when it unloads the FMI 3.0 controller "
            "(fmi4c's double free of a Clock's intervalVariability is fixed): update the "
            "Ecos/OMSimulator row of the README's importer table and then this test "
            "(tests/python/test_ecos.py: assert a clean exit as for the FMI 2.0 pair)",
            pytrace=False,
        )
    complete_results(run)  # "results complete", not "abort before results"
    # It got through the whole run, fmi3Terminate and the simulation's destruction
    # (fmi3FreeInstance), and died when the structure, which owns the loaded FMUs,
    # was destroyed: fmi4c_freeFmu of the controller (valgrind: the README).
    last = ecos_master.STAGES.index("simulation freed")
    assert run.stages == ecos_master.STAGES[: last + 1], run.describe()
    assert run.returncode == -signal.SIGABRT, run.describe()
    assert "double free" in run.stderr or "free()" in run.stderr, run.describe()
