"""Shared fixtures: the command-line binary (for the comparisons with the CLI) and a run
directory written by it."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def cli_binary() -> pathlib.Path:
    """The `rampguard` binary: $RAMPGUARD_BIN, else the release build of this checkout."""
    path = pathlib.Path(os.environ.get("RAMPGUARD_BIN", REPO / "target" / "release" / "rampguard"))
    assert path.is_file(), (
        f"{path} is missing: build it with `cargo build --release` (or set RAMPGUARD_BIN); "
        "the Python tests compare the bindings with the command line"
    )
    return path


@pytest.fixture(scope="session")
def rampguard_bin() -> pathlib.Path:
    return cli_binary()


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    """Runs the binary; fails the test with its output when it exits non-zero."""
    p = subprocess.run([str(cli_binary()), *args], capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"rampguard {' '.join(args)}: {p.stdout}\n{p.stderr}"
    return p


def sets(*assignments: str) -> list:
    out = []
    for a in assignments:
        out += ["--set", a]
    return out


# a coarse, fast grid; a threshold below the fdi preset's calibrated 0.140, so that the runs
# raise alarms to compare
FAST = ("numerics.dx=10", "numerics.order=1", "decision.threshold=0.05")


@pytest.fixture(scope="session")
def fdi_run_dir(tmp_path_factory) -> pathlib.Path:
    """`rampguard run fdi --seed 3` at dx 10 m, first order (summary.json, inputs.jsonl, ...)."""
    d = tmp_path_factory.mktemp("fdi-run")
    cli("run", "fdi", "--seed", "3", "--no-plots", "--out", str(d), *sets(*FAST))
    return d


def load_json(path) -> dict:
    with open(path) as f:
        return json.load(f)


def value(text: str):
    """A --set value as Python: an int, a float, else the text."""
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def scenario(preset: str = "fdi", *assignments: str, **extra):
    """Preset `preset` with FAST, then `assignments` ("path=value") and `extra`
    (`numerics__t_end=60.0` for `numerics.t_end`) applied with Scenario.set."""
    from rampguard import Scenario

    sc = Scenario.preset(preset)
    for a in FAST + assignments:
        path, text = a.split("=", 1)
        sc.set(path, value(text))
    for path, v in extra.items():
        sc.set(path.replace("__", "."), v)
    return sc


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "sumo: needs the sumo extra (pip install ./python[sumo]); skipped without it "
        "unless RAMPGUARD_REQUIRE_SUMO=1 (CI), which makes a missing SUMO a failure")
