"""The quick mode of `./tests/studies` (few plants, short horizons) and its headline claims."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import REPO, fmu_path, CONTROLLER, PLANT


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("studies")
    js = out / "results.json"
    p = subprocess.run(
        [str(REPO / "tests" / "studies"), "--quick", "--out", str(out), "--json", str(js),
         "--controller", str(fmu_path(CONTROLLER)), "--plant", str(fmu_path(PLANT))],
        cwd=REPO, capture_output=True, text=True, timeout=900,
    )
    sys.stdout.write(p.stdout[-4000:])
    assert p.returncode == 0, p.stderr[-4000:]
    return out, json.loads(js.read_text())


def test_writes_results_and_figures(quick):
    out, _ = quick
    text = (out / "results.md").read_text()
    assert "Quick mode" in text
    for f in ("fig3", "fig4", "fig5", "fig8"):
        for s in ("2dsfj", "table1"):
            assert (out / "figures" / f"{f}_{s}.png").stat().st_size > 1000
            assert f"figures/{f}_{s}.png" in text
    for f in ("sweep", "bandwidth", "montecarlo"):
        assert (out / "figures" / f"{f}.png").is_file()


def test_proposed_beats_luenberger(quick):
    s = quick[1]["summary"]
    for pset in ("2dsfj", "table1"):
        assert s[f"{pset}_case1_r1_rms"] < s[f"{pset}_case1_r0_rms"], pset
        assert s[f"{pset}_case1_r1_est_rms"] < s[f"{pset}_case1_r0_est_rms"], pset


def test_second_order_beats_first_in_case1(quick):
    s = quick[1]["summary"]
    for pset in ("2dsfj", "table1"):
        assert s[f"{pset}_case1_r2_rms"] < s[f"{pset}_case1_r1_rms"], pset


def test_every_quick_monte_carlo_plant_stays_stable(quick):
    tab = quick[1]["mc_table"]
    for r in ("0", "1", "2"):
        assert tab[r]["n"] >= 4
        assert tab[r]["stable"] == tab[r]["n"], (r, tab[r])


def test_one_and_two_workers_agree(quick):
    ck = quick[1]["mc_check"]
    assert ck["agree"] and ck["identical"] and ck["runs_identical"], ck["tables"]
    assert ck["n"] == quick[1]["n_mc"]


def test_refused_designs_are_an_outcome(quick):
    statuses = {x["status"] for x in quick[1]["sweep"]}
    assert statuses <= {"ok", "refused"}, statuses


def test_same_compares_bit_for_bit_with_nan_equal_to_nan():
    from studies.report import same

    nan = float("nan")
    assert same({0: [1.0, nan]}, {0: [1.0, nan]}, {0: [1.0, nan]})
    assert not same({0: [1.0, nan]}, {0: [1.0 + 1e-16 * 4, nan]})
    assert not same([("mc", 0, 1), True, 0.5], [("mc", 0, 1), False, 0.5])

