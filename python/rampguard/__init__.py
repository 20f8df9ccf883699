"""rampguard: freeway ramp metering under switching attacks, for Python.

The Rust core (``rampguard._core``) does the work; the same engines as the command line, so
the same numbers:

- ``presets()``, ``Scenario.preset(name)``, ``Scenario.from_toml(text)``,
  ``Scenario.load(path)``; ``scenario.set("numerics.dx", 10)`` takes the command line's paths
  (``modes[id=2].v_f`` is the mode with id 2, also ``modes[1]``: indices are 0-based).
  Problems raise ``ScenarioError`` whose ``problems`` are ``(path, value, rule)`` tuples.
  ``DEFAULT_PRESET`` is the scenario the functions and the environment use when given none
  (the command line's default).
- ``run(scenario, seed=...)`` -> ``RunResult`` (``summary`` is summary.json as a dict,
  ``timeseries`` and ``fields`` numpy arrays, ``to_pandas()``).
- ``calibrate(...)`` and ``campaign(...)``: ``rampguard calibrate`` and ``rampguard campaign``.
- ``Simulation(scenario, seed)``: the loop step by step (``step()``, ``state()``,
  ``set_ramp_rate(u)``, the detector's residuals and alarm at each step).
- ``Monitor(scenario).push(record)``: the online monitor of ``rampguard monitor``.
- ``ExternalPlantLoop(scenario)``: the operator's loop around a road another program simulates
  (``step(y, q_s, readings, mode)`` -> the ramp command the meter applies; ``finish(out_dir)``
  writes a run directory).
- The Gymnasium environment ``rampguard/RampMetering-v0`` (registered on import;
  ``rampguard.env`` documents its spaces, reward and episodes).

Long calls (run, calibrate, campaign, Simulation.run) release the GIL. ``__version__`` is
the package version; ``CODE_VERSION`` adds the commit the engines were built from.
"""

from __future__ import annotations

import os as _os
from typing import Any, Dict, Optional, Sequence, Union

from . import _core
from ._core import (CODE_VERSION, DEFAULT_PRESET, DEFAULT_U_BOUND, ExternalPlantLoop, Monitor,
                    Scenario, Simulation, __version__, presets)
from ._errors import RecordError, ScenarioError, SimulationError
from ._result import RunResult

__all__ = [
    "CODE_VERSION",
    "DEFAULT_PRESET",
    "ExternalPlantLoop",
    "Monitor",
    "RecordError",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "SimulationError",
    "apply_calibration",
    "calibrate",
    "campaign",
    "presets",
    "run",
    "DEFAULT_U_BOUND",
]


def _scenario(scenario: Union[str, Scenario]) -> Scenario:
    from .env import resolve_scenario

    return resolve_scenario(scenario)


def run(scenario: Union[str, Scenario] = DEFAULT_PRESET, seed: Optional[int] = None,
        detect: bool = True, calibration: Union[str, Dict[str, Any], None] = None) -> RunResult:
    """Runs ``scenario`` (a ``Scenario`` or a preset name) with its seed replaced by ``seed``
    when given, as ``rampguard run`` does (``detect=False``: ``rampguard simulate``); with
    ``calibration`` (a calibration.json path or dict) as ``--calibration``. Bit-identical to the
    command line: ``summary`` equals its summary.json."""
    sc = _scenario(scenario)
    if calibration is not None:
        sc = _core.apply_calibration(sc, calibration)
    summary, timeseries, fields, resolved = _core.run(sc, seed, detect)
    return RunResult(summary, timeseries, fields, resolved)


def apply_calibration(scenario: Scenario, calibration: Union[str, Dict[str, Any]]) -> Scenario:
    """A copy of ``scenario`` with the decision rule of a calibration (path or dict)."""
    return _core.apply_calibration(scenario, calibration)


def calibrate(scenario: Union[str, Scenario] = DEFAULT_PRESET, far: float = 0.15, runs: int = 40,
              basis: str = "sample", rule: Optional[str] = None,
              seed: Optional[int] = None) -> Dict[str, Any]:
    """``rampguard calibrate``: the threshold of the scenario's rule (or ``rule``) for a
    false-alarm rate ``far`` per ``basis`` ("sample" or "run") on ``runs`` nominal twins;
    returns calibration.json as a dict."""
    return _core.calibrate(_scenario(scenario), far, runs, basis, rule, seed)


def campaign(spec: Union[str, Scenario], out: Union[str, "_os.PathLike[str]"],
             runs: Optional[int] = None,
             sets: Sequence[str] = (), calibration: Union[str, Dict[str, Any], None] = None,
             threads: Optional[int] = None, shard: Optional[tuple] = None, resume: bool = False,
             limit: Optional[int] = None, force: bool = False) -> Dict[str, Any]:
    """``rampguard campaign``: a campaign file, a preset or a scenario file (a ``Scenario`` is
    written to ``OUT/base.toml`` and run from there) into ``out``; returns campaign.json as a
    dict. ``sets`` are ``--set`` overrides (``"path=value"``), ``shard`` is ``(i, n)``. As on
    the command line, ``out`` holding a campaign is refused (``ValueError``) unless ``resume``
    (same spec only) or ``force`` (replace it)."""
    out = _os.fspath(out)
    if isinstance(spec, Scenario):
        _os.makedirs(out, exist_ok=True)
        path = _os.path.join(out, "base.toml")
        with open(path, "w") as f:
            f.write(spec.to_toml())
        spec = path
    return _core.campaign(spec, out, runs, list(sets), calibration, threads, shard, resume, limit,
                         force)


def _register() -> None:
    import gymnasium as gym

    if "rampguard/RampMetering-v0" not in gym.registry:
        gym.register(id="rampguard/RampMetering-v0", entry_point="rampguard.env:RampMeteringEnv")


_register()


def __dir__() -> list:
    """The public names (PEP 562): what ``__all__`` lists, the version and the ``env`` module;
    not the helpers imported for the annotations (``Any``, ``Dict``, ...)."""
    return sorted(set(__all__) | {"__version__", "env"})
