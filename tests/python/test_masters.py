"""The two co-simulation masters of cosim.py agree with each other."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cosim


def test_masters_agree_on_the_plant_with_time_varying_inputs(plant_fmu):
    common = dict(
        h=1e-3,
        t_end=2.0,
        parameters={"plant.MgL": 0.3, "plant.encoder_counts": 4096},
        inputs={"plant.u": lambda t: 0.2 * math.sin(3 * t), "plant.d": 0.05},
    )
    a = cosim.run_fmpy({"plant": str(plant_fmu)}, [], **common)
    b = cosim.run_libcosim({"plant": str(plant_fmu)}, [], **common)
    assert len(a["time"]) == 2000
    assert a["time"][-1] == pytest.approx(2.0)
    assert np.all(np.diff(a["time"]) > 0)
    # The plant really moved, and both masters logged every output.
    assert np.max(np.abs(a["plant.q_l"])) > 1e-3
    assert set(a) == {"time"} | {f"plant.{n}" for n in cosim.real_outputs(str(plant_fmu))}
    assert cosim.max_abs_difference(a, b) < 1e-9


def test_masters_see_a_changed_parameter(plant_fmu):
    base = dict(h=1e-3, t_end=0.5, inputs={"plant.u": 0.1}, log=["plant.q_l"])
    stiff = cosim.run_fmpy({"plant": str(plant_fmu)}, [], parameters={"plant.K_s": 90.0}, **base)
    soft = cosim.run_fmpy({"plant": str(plant_fmu)}, [], parameters={"plant.K_s": 0.9}, **base)
    assert abs(stiff["plant.q_l"][-1] - soft["plant.q_l"][-1]) > 1e-3
    soft_lc = cosim.run_libcosim(
        {"plant": str(plant_fmu)}, [], parameters={"plant.K_s": 0.9}, **base
    )
    assert np.max(np.abs(soft["plant.q_l"] - soft_lc["plant.q_l"])) < 1e-9


def test_bad_names_are_refused(plant_fmu):
    with pytest.raises(KeyError):
        cosim.run_fmpy({"plant": str(plant_fmu)}, [], h=1e-3, t_end=0.01, inputs={"plant.nope": 1})
    with pytest.raises(ValueError):
        cosim.run_fmpy({"plant": str(plant_fmu)}, [], h=1e-3, t_end=0.01, inputs={"plant.y": 1})
    with pytest.raises(ValueError):
        cosim.run_fmpy({"plant": str(plant_fmu)}, [], h=1e-3, t_end=0.0105)


def test_closed_loop_masters_agree(controller_fmu, plant_fmu):
    """Constant reference, time-varying plant disturbance: the masters agree."""
    common = dict(h=1e-3, t_end=1.0, u_m=0.5, d=lambda t: 0.05 * math.sin(20 * t))
    a = cosim.closed_loop(cosim.run_fmpy, str(controller_fmu), str(plant_fmu), **common)
    b = cosim.closed_loop(cosim.run_libcosim, str(controller_fmu), str(plant_fmu), **common)
    assert np.all(np.isfinite(a["controller.u"]))
    assert np.max(np.abs(a["controller.u"])) > 1e-3
    assert np.max(np.abs(a["plant.q_l"])) > 1e-3
    # The loop signals agree absolutely; the large internal ones (sigma ~ 1e4) relatively.
    for k in ["controller.u", "plant.y", "plant.q_l", "plant.q_m"]:
        assert np.max(np.abs(a[k] - b[k])) < 1e-9, k
    assert cosim.max_scaled_difference(a, b) < 1e-9


def test_libcosim_refuses_a_time_varying_input_with_feedthrough(controller_fmu, plant_fmu):
    deps = cosim.direct_dependencies(str(controller_fmu))
    step = lambda t: 0.5 if t >= 0.1 else 0.0  # noqa: E731
    slaves = {"controller": str(controller_fmu), "plant": str(plant_fmu)}
    conflicts = cosim.feedthrough_conflicts(slaves, cosim.CLOSED_LOOP, {"controller.u_m": step})
    if "u_m" in deps.get("u", []):
        assert conflicts == [("controller.u_m", "controller.u")]
        with pytest.raises(ValueError, match="one step late"):
            cosim.closed_loop(
                cosim.run_libcosim, str(controller_fmu), str(plant_fmu), h=1e-3, t_end=0.2, u_m=step
            )
    else:
        assert conflicts == []
    # A constant reference is set during initialization: no conflict.
    assert cosim.feedthrough_conflicts(slaves, cosim.CLOSED_LOOP, {"controller.u_m": 0.5}) == []
