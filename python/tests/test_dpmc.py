"""The Python package against the command line: the same campaign, seeds and backend give
the same bytes, and the DataFrames hold the numbers."""

import os
import pathlib
import subprocess

import numpy as np

import dpmc

REPO = pathlib.Path(os.environ.get("DPMC_REPO", pathlib.Path(__file__).resolve().parents[2]))
CLI = os.environ.get("DPMC_CLI", str(REPO / "target" / "release" / "dpmc"))
CAMPAIGN = REPO / "campaigns" / "drillship-1to40.toml"


def test_the_shipped_campaign_gives_the_summary_of_the_cli(tmp_path):
    res = dpmc.run(str(CAMPAIGN), seeds=2, backend="cpu")
    out = tmp_path / "cli"
    subprocess.run(
        [CLI, "run", str(CAMPAIGN), "--seeds", "2", "--backend", "cpu", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    assert res.summary_csv == (out / "summary.csv").read_text()
    assert res.realisations_csv == (out / "realisations.csv").read_text()
    # 27 conditions (3 methods x 3 headings x 3 environments), 2 seeds each.
    assert len(res.summary) == 27 and len(res.realisations) == 54
    assert res.outcomes is res.realisations
    radius = res.realisations["radius_max_m"].to_numpy()
    assert radius.dtype == np.float64 and np.all(radius > 0)
    beam = res.summary[(res.summary.method == "dp") & (res.summary.wave_heading_deg == 90.0)]
    assert np.all(beam["mean_fy_n"].abs() > beam["mean_fx_n"].abs())


def test_bad_input_is_a_python_error_that_names_the_problem(tmp_path):
    try:
        dpmc.run(str(tmp_path / "missing.toml"))
    except ValueError as e:
        assert "missing.toml" in str(e)
    else:
        raise AssertionError("a missing campaign must raise")
    try:
        dpmc.run(str(CAMPAIGN), seeds=1, backend="quantum")
    except ValueError as e:
        assert "quantum" in str(e) and "cpu" in str(e)
    else:
        raise AssertionError("an unknown backend must raise")


def test_the_module_lists_its_api_and_takes_an_adapter():
    assert dir(dpmc) == sorted(dpmc.__all__)
    assert not {"pd", "json", "io"} & set(dir(dpmc))
    # A named adapter that no machine has is refused by name, not ignored.
    try:
        dpmc.run(str(CAMPAIGN), seeds=1, backend="gpu", adapter="no-such-adapter-xyz")
    except ValueError as e:
        assert "no-such-adapter-xyz" in str(e), str(e)
    else:
        raise AssertionError("a named adapter that does not exist must raise")


def test_version_is_the_engines():
    assert dpmc.__version__ == "0.1.0"


def test_diagnose_returns_the_diagnosis_it_writes(tmp_path):
    twin = tmp_path / "twin.csv"
    subprocess.run(
        [CLI, "twin", str(REPO / "tests/data/twin-small.toml"), "--effect", "thrust_efficiency=0.8",
         "--seeds", "2", "--items", str(REPO / "data/drillship-1to40/stationkeeping.csv"),
         "--uncertainty", str(REPO / "data/drillship-1to40/uncertainty.csv"), "--out", str(twin)],
        check=True,
        capture_output=True,
    )
    out = tmp_path / "diagnosis"
    d = dpmc.diagnose(
        str(REPO / "tests/data/twin-small.toml"),
        str(twin),
        str(out),
        uncertainty=str(REPO / "data/drillship-1to40/uncertainty.csv"),
        seeds=2,
    )
    assert d["verdict"] in ("named", "none", "unexplained", "inconsistent input")
    assert {"effects", "ranking", "detectability", "families"} <= set(d)
    assert (out / "diagnosis.md").exists() and (out / "calibrated.toml").exists()
    assert not (out / "diagnosis.partial").exists()


def test_capability_returns_the_polar_table(tmp_path):
    text = (REPO / "campaigns/drillship-capability.toml").read_text()
    text = text.replace('"../', '"' + str(REPO) + "/")
    for key, value in [("heading_step_deg", "90.0"), ("seeds", "2"), ("seeds_step", "2"),
                       ("max_seeds", "2"), ("duration_s", "1200.0"), ("single_failures", "false")]:
        lines = [f"{key} = {value}" if l.split("=")[0].strip() == key else l for l in text.splitlines()]
        text = "\n".join(lines) + "\n"
    # No redundancy-group failures either: the intact vessel only.
    text = text.replace("single_failures = false", "single_failures = false\ngroup_failures = false")
    campaign = tmp_path / "cap.toml"
    campaign.write_text(text)
    cap = dpmc.capability(str(campaign), str(tmp_path / "cap"))
    assert len(cap) == 4  # intact at 0, 90, 180 and 270 deg
    assert (tmp_path / "cap" / "capability.csv").read_text().count("\n") == len(cap) + 1
