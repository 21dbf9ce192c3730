"""dpmc from Python: Monte Carlo stationkeeping campaigns for DP and moored vessels.

The engine is the Rust library (``dpmc._dpmc``); these functions load a campaign file as the
command line does, run it on the CPU reference path or a GPU, and return pandas DataFrames
(and numpy arrays through ``DataFrame.to_numpy()``) with the same numbers the command line
writes to ``realisations.csv`` and ``summary.csv``.

    import dpmc
    res = dpmc.run("campaigns/drillship-1to40.toml", seeds=4)
    res.summary[["method", "wave_heading_deg", "environment", "mean_fx_n"]]
    radius = res.realisations["radius_max_m"].to_numpy()
"""

from __future__ import annotations

import io as _io
import json as _json
import os as _os
import tempfile as _tempfile
from dataclasses import dataclass as _dataclass
from typing import Optional, Sequence

import pandas as _pd

# Mesa's Vulkan loader warns on every adapter query when XDG_RUNTIME_DIR is unset (headless
# machines, containers); the command line sets it the same way before any wgpu call.
_os.environ.setdefault("XDG_RUNTIME_DIR", _tempfile.gettempdir())

from . import _dpmc  # noqa: E402

__all__ = ["Run", "run", "diagnose", "capability", "__version__"]
__version__ = _dpmc.version()


@_dataclass
class Run:
    """A campaign's results: ``realisations``, one row per realisation (``realisations.csv``),
    and ``summary``, one row per condition (``summary.csv``)."""

    realisations: "_pd.DataFrame"
    summary: "_pd.DataFrame"
    #: The CSV text of ``realisations.csv`` and ``summary.csv`` as the command line writes them.
    realisations_csv: str
    summary_csv: str

    @property
    def outcomes(self) -> "_pd.DataFrame":
        """The former name of ``realisations``."""
        return self.realisations


def _frame(text: str) -> "_pd.DataFrame":
    return _pd.read_csv(_io.StringIO(text), comment="#")


def run(
    campaign: str,
    seeds: Optional[int] = None,
    backend: str = "cpu",
    threads: int = 0,
    effects: Sequence[str] = (),
    adapter: Optional[str] = None,
    controller=None,
) -> Run:
    """Run ``campaign`` (a TOML file) with ``seeds`` wave seeds per condition (default: the
    campaign's) on ``backend`` ("cpu", "gpu" or "auto"), with ``effects`` applied as
    ``--effect`` does (e.g. ``["thrust_efficiency=0.9"]``); ``adapter`` names the GPU adapter
    as ``--adapter`` does (e.g. "llvmpipe", Mesa's software adapter, which "gpu" otherwise
    passes over).

    ``controller``: a Python DP control law in place of the built-in PD(+I), for prototyping
    (docs/controller.md). ``controller(setup)`` is called once per realisation with a dict
    (``dt_s``, gains ``p``, ``d``, ``i``, ``integral_limit``, ``steady_load``, thruster
    ``thruster_x``, ``thruster_y``, ``max_thrust``) and returns an object whose
    ``step(input)`` gets a dict (``time_s``, ``measured``, ``estimate``, ``estimate_rate``,
    ``error_body``, ``velocity_body``, ``wind_load``, ``azimuth``, ``lost_thrusters``) and
    returns the demand ``[X, Y, N]`` (N, N, N m, body axes) or ``{"thrust": [...],
    "azimuth": [...]}``. It runs on the CPU reference engine under the GIL, one call a step:
    slow (a compiled library through the C ABI is the way to run a campaign)."""
    table, summary = _dpmc.run(str(campaign), seeds, backend, threads, list(effects), adapter, controller)
    return Run(_frame(table), _frame(summary), table, summary)


def diagnose(
    campaign: str,
    measured: str,
    out: str,
    uncertainty: Optional[str] = None,
    seeds: int = 8,
    backend: str = "cpu",
    threads: int = 0,
    quantities: Sequence[str] = (),
    adapter: Optional[str] = None,
) -> dict:
    """The missing-effect workflow (``dpmc diagnose``) into the folder ``out``; returns the
    diagnosis (``diagnosis.json``) as a dict: verdict, named effects with intervals, ranking,
    families, detectability, items before and after."""
    text = _dpmc.diagnose(
        str(campaign), str(measured), str(out), uncertainty, seeds, backend, threads, list(quantities), adapter
    )
    return _json.loads(text)


def capability(
    campaign: str,
    out: str,
    backend: str = "cpu",
    threads: int = 0,
    adapter: Optional[str] = None,
    controller=None,
) -> "_pd.DataFrame":
    """The DP capability study (``dpmc capability``) into ``out``; returns ``capability.csv``:
    per configuration and heading, the capability number held with the required probability and
    the static references. ``controller``: a Python control law, as :func:`run` takes it."""
    return _frame(_dpmc.capability(str(campaign), str(out), backend, threads, adapter, controller))


def __dir__():
    """``dir(dpmc)`` lists the API (``__all__``), not the modules it imports."""
    return sorted(__all__)
