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


class PythonPD:
    """dpmc's built-in PD(+I) law as a Python controller (docs/controller.md)."""

    def __init__(self, setup):
        self.p, self.d, self.i = setup["p"], setup["d"], setup["i"]
        self.dt = setup["dt_s"]
        self.bound = [lim / i if i > 0 else 0.0 for lim, i in zip(setup["integral_limit"], self.i)]
        self.integral = [
            min(max(-f / i, -b), b) if i > 0 else 0.0 for f, i, b in zip(setup["steady_load"], self.i, self.bound)
        ]

    def step(self, m):
        tau = []
        for k in range(3):
            e = m["error_body"][k]
            if self.i[k] > 0:
                self.integral[k] = min(max(self.integral[k] + e * self.dt, -self.bound[k]), self.bound[k])
            tau.append(self.p[k] * e - self.d[k] * m["velocity_body"][k] + self.i[k] * self.integral[k] - m["wind_load"][k])
        return tau


def small_dp_campaign(tmp_path):
    vessel = REPO / "data" / "vessels" / "drillship-1to40.toml"
    text = f"""vessel = "{vessel}"
methods = ["dp"]
headings_deg = [90.0]
gain_sets = ["pid"]
[campaign]
name = "python-controller"
seed = 7
seeds = 2
scale = "model"
lambda = 40.0
g = 9.808
[time]
dt_s = 0.05
duration_s = 40.0
warmup_s = 5.0
[gains.pid]
p_surge_n_per_m = 150.0
d_surge_ns_per_m = 427.2
p_sway_n_per_m = 151.4
d_sway_ns_per_m = 980.6
p_yaw_nm_per_deg = 13.6
d_yaw_nms_per_deg = 100.0
i_surge_n_per_ms = 5.0
i_sway_n_per_ms = 5.0
i_yaw_nm_per_degs = 0.5
[waves]
hs_m = 0.092
tp_s = 1.534
components = 40
[dp]
wind_feedforward = true
[[environment]]
name = "beam"
wind = {{ speed_mps = 1.79, direction_deg = 90.0 }}
"""
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def test_a_python_controller_gives_the_built_in_law(tmp_path):
    campaign = small_dp_campaign(tmp_path)
    built_in = dpmc.run(str(campaign), backend="cpu")
    calls = []

    def factory(setup):
        calls.append(setup["dt_s"])
        return PythonPD(setup)

    mine = dpmc.run(str(campaign), backend="cpu", controller=factory)
    assert len(calls) == 2, "one controller per realisation"
    # The built-in ran on the lanes engine, the callback on the reference: round-off apart.
    for col in ["radius_max_m", "mean_fy_n", "sd_fy_n", "max_thrust_utilisation"]:
        a, b = built_in.realisations[col].to_numpy(), mine.realisations[col].to_numpy()
        assert np.allclose(a, b, rtol=1e-9, atol=1e-12), (col, a, b)
    # A law that gives no thrust lets the vessel drift off far more.
    idle = dpmc.run(str(campaign), backend="cpu", controller=lambda s: type("Idle", (), {"step": lambda self, m: [0.0] * 3})())
    assert np.all(idle.realisations["radius_max_m"].to_numpy() > 2 * built_in.realisations["radius_max_m"].to_numpy())


def test_a_failing_python_controller_stops_the_run_with_its_message(tmp_path):
    campaign = small_dp_campaign(tmp_path)

    class Broken:
        def __init__(self, setup):
            pass

        def step(self, m):
            raise RuntimeError("no thrust today")

    try:
        dpmc.run(str(campaign), backend="cpu", controller=Broken)
    except BaseException as e:  # a Rust panic reaches Python as pyo3's PanicException
        assert "no thrust today" in str(e) and "Python callback" in str(e), str(e)
    else:
        raise AssertionError("the run must fail")
