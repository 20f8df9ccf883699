"""The Gymnasium environment ``rampguard/RampMetering-v0``: an agent meters the on-ramp of the
simulated freeway while the scenario's attack acts on the channel between the agent and the
meter, and the scenario's detector watches.

``gym.make("rampguard/RampMetering-v0")`` runs the command line's default scenario,
``rampguard.DEFAULT_PRESET`` (``fdi-sensors``: case study II with a loop detector at 100 m and the
nonlinear detector). Arguments:

- ``scenario``: a preset name, a TOML text, a file path or a ``rampguard.Scenario``.
- ``control_period_s`` (default 1.0): one env step is one control period, a whole number of
  loop steps. When the scenario sets neither ``numerics.sample_dt`` nor ``numerics.dt`` the
  loop period is ``control_period_s / n`` for the smallest ``n`` the plant can cover with its
  CFL substeps (``n = 1`` on the case-study grids); otherwise ``control_period_s`` must be a
  whole number of the scenario's loop periods.
- ``full_state`` (default False): the observation is then a dict ``{"sensors", "rho", "v"}``.
- ``reward_weights`` (default ``(1.0, 1.0)``): the weights of the vehicle-seconds on the road
  and in the queues; ``reward_fn(info) -> float`` replaces the reward altogether.
- ``meter`` (default ``"physical"``): the agent's ``U`` sets the ramp release
  ``r = clip(r* + U, r_min, r_max)`` from a ramp queue fed by the ramp's arrivals, never more
  than is queued, and the mainline is never metered; ``"paper"`` keeps the paper's
  ``q_in = q_s + U`` (where a negative ``U`` removes mainline vehicles).

Spaces and rules:

- **Action**: ``Box(u_min, u_max, (1,), float32)``, the ramp command ``U`` [veh/s] (physical
  meter: the release ``r* + U``, clipped; paper: ``q_in = q_s + U``, clipped at 0): the meter's
  ``control.u_min`` / ``control.u_max`` when set, otherwise ``[-1, 1]`` veh/s (a ramp lane
  carries about 1 veh/s). Actions outside are clipped. The command is held over the period.
- **Observation**: ``Box(0, high, (channels,), float64)``, the scenario's sensors (measured,
  with their noise) at the end of the period, in channel order (``env.unwrapped.channels``):
  flow [veh/s], speed [m/s], density [veh/m], ``high`` twice the physical bound
  (``2 rho_max v_max``, ``2 v_max``, ``2 rho_max``, ``v_max = max v_f + half-width``);
  readings are clipped to the box. With ``full_state`` also ``rho`` (0..rho_max) and ``v``
  (0..2 v_max) per cell.
- **Reward** (default): minus the total time spent during the step, on the road and in the
  queues (upstream of the inlet and, with the physical meter, on the ramp), in vehicle-seconds:
  ``-(road_weight * road + queue_weight * queue)`` (their sum over
  an episode is ``-3600 * vehicle_hours_total`` of summary.json).
- **Attacks**: the scenario's ``[attack]`` acts on the agent's channel: DoS holds the last
  command the meter received before the onset, FDI makes the meter apply the target mode's
  proportional law, replay plays back the commands recorded in its window. The detector is
  told the command the agent sent; ``info`` carries ``r``, ``stat``, ``alarm``,
  ``alarm_raised`` (during this step) and ``hypothesis``, and, as ground truth for analysis
  (not an observation), ``u_applied``, ``q_s``, ``queue``, ``ramp_queue``.
- **Episodes**: time is in seconds throughout (``info["t"]``); each step advances the plant by
  exactly ``control_period_s``; ``truncated`` is True at ``numerics.t_end``
  (``t_end / control_period_s`` steps), ``terminated`` only when the simulation breaks down
  (``info["error"]``). ``reset(seed=s)`` runs the scenario with seed ``s`` (the draws of
  ``rampguard run --seed s``), deterministically; ``reset()`` draws a seed from the env's
  generator.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core


def resolve_scenario(scenario: Union[str, "_core.Scenario", None]) -> "_core.Scenario":
    """A ``Scenario`` from a preset name, a TOML text, a file path or a ``Scenario``."""
    if scenario is None:
        return _core.Scenario.preset(_core.DEFAULT_PRESET)
    if isinstance(scenario, _core.Scenario):
        return scenario.copy()
    if not isinstance(scenario, str):
        raise TypeError("scenario must be a preset name, a TOML text, a path or a Scenario")
    if scenario in _core.presets():
        return _core.Scenario.preset(scenario)
    if "\n" in scenario or "=" in scenario:
        return _core.Scenario.from_toml(scenario)
    if os.path.exists(scenario):
        return _core.Scenario.load(scenario)
    return _core.Scenario.preset(scenario)  # raises ScenarioError listing the presets


class RampMeteringEnv(gym.Env):
    """Ramp metering of the rampguard freeway segment (see the module documentation)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Union[str, "_core.Scenario", None] = _core.DEFAULT_PRESET,
        control_period_s: float = 1.0,
        full_state: bool = False,
        reward_weights: Sequence[float] = (1.0, 1.0),
        reward_fn: Optional[Callable[[Dict[str, Any]], float]] = None,
        render_mode: Optional[str] = None,
        meter: str = "physical",
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: this environment does not render")
        road, queue = (float(w) for w in reward_weights)
        self._core = _core.EnvCore(
            resolve_scenario(scenario), float(control_period_s), bool(full_state), road, queue,
            str(meter),
        )
        self._reward_fn = reward_fn
        lo, hi = self._core.action_bounds
        self.action_space = spaces.Box(
            low=np.float32(lo), high=np.float32(hi), shape=(1,), dtype=np.float32
        )
        low, high = self._core.observation_bounds
        sensors = spaces.Box(
            low=np.array(low, dtype=np.float64), high=np.array(high, dtype=np.float64),
            dtype=np.float64,
        )
        if full_state:
            n = self._core.cells
            rho_max, v_max = self._core.state_bounds
            self.observation_space = spaces.Dict({
                "sensors": sensors,
                "rho": spaces.Box(0.0, rho_max, (n,), np.float64),
                "v": spaces.Box(0.0, v_max, (n,), np.float64),
            })
        else:
            self.observation_space = sensors
        self.render_mode = None

    @property
    def channels(self) -> Sequence[str]:
        """The sensor channels, in observation order (timeseries.csv column names)."""
        return self._core.channels

    @property
    def scenario(self) -> "_core.Scenario":
        """The scenario as the environment runs it (its loop period in place)."""
        return self._core.scenario

    @property
    def control_period_s(self) -> float:
        """Seconds per step."""
        return self._core.control_period_s

    def state(self) -> Tuple[np.ndarray, np.ndarray]:
        """The plant's state now: ``(rho, v)`` per cell."""
        return self._core.state()

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        run_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        return self._core.reset(run_seed)

    def step(self, action):
        if self._reward_fn is None:
            return self._core.step(action)
        obs, _, terminated, truncated, info = self._core.step(action)
        return obs, float(self._reward_fn(info)), terminated, truncated, info
