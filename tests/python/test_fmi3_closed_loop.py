"""The FMI 3.0 FMUs in closed loop are the FMI 2.0 FMUs, bit for bit.

Over 20 s at 1 ms, Case I (the corner plant, current limit) and Case II (input
disturbance, no limit) of tests/python/test_closed_loop.py, filter order r = 0, 1, 2:

- FMI 3.0 controller (Co-Simulation, fmi3DoStep) with the FMI 3.0 plant against the
  FMI 2.0 pair, both in the same fmpy master loop (cosim.run_fmpy3 / cosim.run_fmpy);
- the FMI 3.0 controller in Scheduled Execution (fmi3ActivateModelPartition of the clock
  `sample` at every t_k = k T_s, the plant stepped between activations) against the same;
- (two of the cases) the FMI 3.0 controller in Co-Simulation with event mode, `sample`
  ticked in event mode at every t_k, against the same.

Every Real output of both FMUs is logged after every step (the plant's y, q_l, ..., z;
the controller's u, sigma, x_hat, e_hat, x_m, y_m), and the current the plant was given
(``plant.u``), and must be equal to the last bit. One reading differs by the interfaces'
timing, not by the computation: after a Co-Simulation step to t_{k+1} the controller's
``u`` is already the command of the next sample (predictor form: u_{k+1} for the u_m it
has), after an activation at t_k it is the u_k that sample computed. So for Scheduled
Execution ``controller.u`` is compared with the command the Co-Simulation plant got in
that step (``plant.u``), and equals it bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from conftest import CONTROLLER, PLANT, fmu3_path, fmu_path
from test_closed_loop import CORNER, H, NOMINAL, T_END, case_ii_disturbance, square


def setup(case: str, r: int) -> dict:
    """The closed-loop arguments of test_closed_loop.run for one case."""
    plant = {k: NOMINAL[k] * CORNER[k] for k in NOMINAL}
    plant["MgL"] = NOMINAL["J_l"]
    ctrl = {"filter_order": r, "observer_bandwidth": 50.0}
    disturbance = 0.0
    if case == "II":
        plant["u_max"] = 0.0
        ctrl.update({"u_min": -1e6, "u_max": 1e6})
        disturbance = case_ii_disturbance
    return dict(h=H, t_end=T_END, controller_parameters=ctrl, plant_parameters=plant,
                u_m=square, d=disturbance)


CASES = [(case, r) for case in ("I", "II") for r in (0, 1, 2)]


@pytest.fixture(scope="module")
def fmi2_runs():
    return {}


def log_names() -> list[str]:
    """Every Real output of both FMI 2.0 FMUs, and the plant's input ``u``."""
    return ([f"controller.{n}" for n in cosim.real_outputs(str(fmu_path(CONTROLLER)))]
            + [f"plant.{n}" for n in cosim.real_outputs(str(fmu_path(PLANT)))] + ["plant.u"])


def fmi2_run(cache, case, r):
    if (case, r) not in cache:
        cache[(case, r)] = cosim.closed_loop(
            cosim.run_fmpy, str(fmu_path(CONTROLLER)), str(fmu_path(PLANT)),
            log=log_names(), **setup(case, r))
    return cache[(case, r)]


def assert_bit_identical(got: dict, want: dict, what: str, min_signals: int = 20) -> None:
    """Every signal of ``want`` (``"time"`` among them) equal in ``got`` to the last
    bit; at least ``min_signals`` besides the time (y, u, every estimate: not a
    handful)."""
    assert sorted(got) == sorted(want), f"{what}: logged signals differ"
    assert len(want) - 1 >= min_signals, sorted(want)
    for k in want:
        a, b = np.asarray(got[k]), np.asarray(want[k])
        assert a.shape == b.shape, (what, k)
        same = a.view(np.uint64) == b.view(np.uint64)
        if not same.all():
            i = int(np.argmin(same))
            pytest.fail(f"{what}: {k} differs first at step {i} (t = {want['time'][i]} s): "
                        f"{a[i]!r} against {b[i]!r} (max |diff| {np.max(np.abs(a - b)):.3g})")


@pytest.mark.parametrize("case,r", CASES, ids=[f"case{c}-r{r}" for c, r in CASES])
def test_fmi3_cosimulation_pair_is_the_fmi2_pair(fmi2_runs, case, r):
    want = fmi2_run(fmi2_runs, case, r)
    got = cosim.closed_loop(
        cosim.run_fmpy3, str(fmu3_path(CONTROLLER)), str(fmu3_path(PLANT)),
        log=log_names(), **setup(case, r))
    assert_bit_identical(got, want, f"FMI 3.0 CS, case {case}, r = {r}")
    # the loop did something: the link tracks the square wave
    assert np.ptp(got["plant.q_l"]) > 0.5


@pytest.mark.parametrize("case,r", CASES, ids=[f"case{c}-r{r}" for c, r in CASES])
def test_scheduled_execution_is_the_cosimulation_loop(fmi2_runs, case, r):
    want = fmi2_run(fmi2_runs, case, r)
    messages = []
    got = cosim.closed_loop(
        lambda *a, **k: cosim.run_fmpy3_scheduled(*a, messages=messages, **k),
        str(fmu3_path(CONTROLLER)), str(fmu3_path(PLANT)), log=log_names(), **setup(case, r))
    # the scheduled controller's u after the activation at t_k is the u_k the plant got
    np.testing.assert_array_equal(got["controller.u"], got["plant.u"])
    want = dict(want, **{"controller.u": want["plant.u"]})
    assert_bit_identical(got, want, f"FMI 3.0 SE, case {case}, r = {r}")
    errors = [m for m in messages if m[1] >= 3]  # fmi3Error, fmi3Fatal
    assert errors == []


@pytest.mark.parametrize("case,r", [("I", 2), ("II", 1)], ids=["caseI-r2", "caseII-r1"])
def test_cosimulation_with_event_mode_ticks_is_the_same_loop(fmi2_runs, case, r):
    """The FMI 3.0 controller in Co-Simulation with eventModeUsed = true, its clock
    `sample` ticked in event mode at every t_k (fmi3SetClock + fmi3UpdateDiscreteStates,
    nextEventTime = t_{k+1}), then stepped: the same loop, every signal bit for bit."""
    want = fmi2_run(fmi2_runs, case, r)
    got = cosim.closed_loop(
        cosim.run_fmpy3_event_mode, str(fmu3_path(CONTROLLER)), str(fmu3_path(PLANT)),
        log=log_names(), **setup(case, r))
    assert_bit_identical(got, want, f"FMI 3.0 CS with event mode, case {case}, r = {r}")


def test_bit_comparison_catches_one_ulp():
    """The comparison above is exact: one ulp in one sample of one signal fails it."""
    want = {"time": np.arange(3.0), **{f"s{i}": np.linspace(0, 1, 3) for i in range(21)}}
    got = {k: v.copy() for k, v in want.items()}
    assert_bit_identical(got, want, "same")
    got["s7"][1] = np.nextafter(got["s7"][1], 2.0)
    with pytest.raises(pytest.fail.Exception, match="s7 differs first at step 1"):
        assert_bit_identical(got, want, "one ulp")


def test_scheduled_master_refuses_an_interval_that_is_not_its_step():
    """The SE master reads the clock's interval (fmi3GetIntervalDecimal in
    initialization mode): T_s = 2 ms against a 1 ms loop is refused, not run."""
    with pytest.raises(ValueError, match="interval 0.002 s, the master steps 0.001 s"):
        cosim.closed_loop(
            cosim.run_fmpy3_scheduled, str(fmu3_path(CONTROLLER)), str(fmu3_path(PLANT)),
            h=H, t_end=0.01, controller_parameters={"sample_period": 2e-3})
