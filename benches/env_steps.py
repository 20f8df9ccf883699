"""Env steps per second of rampguard/RampMetering-v0 and of PDEControlGym's TrafficPDE1D, side
by side in one process, interleaved (the machine is shared: rounds alternate the two and the
medians are reported).

    python3 benches/env_steps.py --peer /path/to/PDEControlGym [--venv DIR] [--seconds 2]

The peer is not on PyPI and is never copied here: this script creates a venv (default
/tmp/rampguard-bench-venv, reused when it has both packages), installs ./python and the peer
checkout into it with pip, and re-runs itself inside it.

Configurations (both at dx = 10 m, first order):
- rampguard: the fdi preset with numerics.dx=10, numerics.order=1 (1 km, 100 cells, detector
  bank on), one step = one control period of 1 s (the default) and of 0.25 s, through
  gym.make and unwrapped; episodes of 600 s, resets included.
- PDEControlGym: TrafficPDE1D as in its notebooks (X = 500 m, dx = 10 m, dt = 0.25 s,
  T = 240 s, inlet control, control_freq = 1), one step = one PDE step of 0.25 s. Its
  terminate() compares a time in seconds with T/dt, a step count, so only the first 960 of an
  episode's 3840 steps advance the PDE; "PDE steps" counts those only (reset at T), "as
  shipped" runs its own episodes.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import pathlib
import statistics
import subprocess
import sys
import time
import types

REPO = pathlib.Path(__file__).resolve().parents[1]


def ensure_venv(venv: pathlib.Path, peer: pathlib.Path) -> pathlib.Path:
    """The venv's python, with rampguard (./python) and the peer installed by pip."""
    py = venv / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    if subprocess.run([str(py), __file__, "--probe"], capture_output=True).returncode != 0:
        pip = [str(py), "-m", "pip", "install", "-q"]
        subprocess.run(pip + ["--upgrade", "pip"], check=True)
        subprocess.run(pip + [str(REPO / "python")], check=True)
        subprocess.run(pip + [str(peer)], check=True)
    return py


def import_peer():
    """Imports TrafficPDE1D. The checkout's top-level pde_control_gym/__init__.py has a syntax
    error (two `id=` in one register call, at commit cd267eb); when it does not import, a bare
    package module stands in for it so that the subpackages import as they are."""
    try:
        importlib.import_module("pde_control_gym")
    except SyntaxError:
        spec = importlib.util.find_spec("pde_control_gym")
        pkg = types.ModuleType("pde_control_gym")
        pkg.__path__ = list(spec.submodule_search_locations)
        sys.modules["pde_control_gym"] = pkg
    mod = importlib.import_module("pde_control_gym.src.environments1d.traffic_arz_env")
    rewards = importlib.import_module("pde_control_gym.src.rewards")
    return mod.TrafficPDE1D, rewards.TrafficARZReward


def rate(step, reset, seconds):
    """Steps per second of `step()` over `seconds` of wall time; `step` returns True when the
    episode must be reset (`reset` is timed too)."""
    reset()
    n = 0
    start = time.perf_counter()
    end = start + seconds
    while True:
        for _ in range(200):
            if step():
                reset()
            n += 1
        now = time.perf_counter()
        if now >= end:
            return n / (now - start)


def ours(period, wrapped):
    import gymnasium as gym
    import numpy as np

    import rampguard
    import rampguard.env

    sc = rampguard.Scenario.preset("fdi")
    sc.set("numerics.dx", 10)
    sc.set("numerics.order", 1)
    if wrapped:
        env = gym.make("rampguard/RampMetering-v0", scenario=sc, control_period_s=period)
    else:
        env = rampguard.env.RampMeteringEnv(sc, control_period_s=period)
    a = np.zeros(1, dtype=np.float32)
    seed = [0]

    def reset():
        seed[0] += 1
        env.reset(seed=seed[0])

    def step():
        _, _, term, trunc, _ = env.step(a)
        return term or trunc

    return step, reset


def peer(as_shipped):
    import contextlib
    import io

    import numpy as np

    TrafficPDE1D, TrafficARZReward = import_peer()
    with contextlib.redirect_stdout(io.StringIO()):  # it prints on construction
        env = TrafficPDE1D(T=240, dt=0.25, X=500, dx=10, reward_class=TrafficARZReward(),
                           simulation_type="inlet", v_steady=10, ro_steady=0.12, v_max=40,
                           ro_max=0.16, tau=60, limit_pde_state_size=False, control_freq=1)
    a = np.array([env.qs])

    def reset():
        env.reset()
        env.time_index = 0

    def step():
        _, _, done, trunc, _ = env.step(a)
        if as_shipped:
            return done or trunc
        # the PDE advances while time_index (seconds, += dt per step) < T: stop before the
        # first step that would not advance it
        return env.time_index + env.dt >= env.T

    return step, reset


def inner(seconds: float, rounds: int):
    configs = [
        ("rampguard, 1 s per step, gym.make", lambda: ours(1.0, True)),
        ("rampguard, 1 s per step, unwrapped", lambda: ours(1.0, False)),
        ("rampguard, 0.25 s per step, unwrapped", lambda: ours(0.25, False)),
        ("PDEControlGym TrafficPDE1D, PDE steps", lambda: peer(False)),
        ("PDEControlGym TrafficPDE1D, as shipped", lambda: peer(True)),
    ]
    built = [(name, make()) for name, make in configs]
    rates = {name: [] for name, _ in built}
    for _ in range(rounds):
        for name, (step, reset) in built:
            rates[name].append(rate(step, reset, seconds))
    med = {k: statistics.median(v) for k, v in rates.items()}
    base = med["PDEControlGym TrafficPDE1D, PDE steps"]
    print(f"python {sys.version.split()[0]}, {rounds} rounds of {seconds} s each, medians")
    print(f"{'configuration':<42} {'steps/s':>10} {'us/step':>8} {'vs peer':>8}")
    for name, r in med.items():
        print(f"{name:<42} {r:>10.0f} {1e6 / r:>8.1f} {r / base:>7.1f}x")


def main():
    ap = argparse.ArgumentParser(description="env steps/s, rampguard vs PDEControlGym")
    ap.add_argument("--peer", type=pathlib.Path, help="a PDEControlGym checkout")
    ap.add_argument("--venv", type=pathlib.Path, default=pathlib.Path("/tmp/rampguard-bench-venv"))
    ap.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--probe", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.probe:
        import rampguard  # noqa: F401

        import_peer()
        return
    if a.inner:
        inner(a.seconds, a.rounds)
        return
    if a.peer is None or not (a.peer / "pde_control_gym").is_dir():
        ap.error("--peer must be a PDEControlGym checkout (holding pde_control_gym/)")
    py = ensure_venv(a.venv, a.peer.resolve())
    os.execv(str(py), [str(py), __file__, "--inner", "--seconds", str(a.seconds),
                       "--rounds", str(a.rounds)])


if __name__ == "__main__":
    main()
