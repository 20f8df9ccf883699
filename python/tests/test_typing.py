"""The package's public face: the stubs of the Rust extension match the built module, the
package is marked typed, ``dir(rampguard)`` lists the API only, ``__version__`` is the
installed version, defaults are the command line's, and errors speak Python."""

import ast
import importlib.metadata
import pathlib

import pytest

import rampguard
from rampguard import _core

from conftest import cli

PKG = pathlib.Path(rampguard.__file__).parent


def public(names):
    return {n for n in names if not n.startswith("_") or n == "__version__"}


def stub_names():
    """Top-level names of _core.pyi, and the public members of each class it declares."""
    tree = ast.parse((PKG / "_core.pyi").read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        elif isinstance(node, ast.Assign):
            top.update(t.id for t in node.targets if isinstance(t, ast.Name))
        if isinstance(node, ast.ClassDef):
            members[node.name] = {
                n.name for n in node.body if isinstance(n, ast.FunctionDef)
            }
    return top, members


def test_the_stubs_declare_exactly_what_the_extension_has():
    top, members = stub_names()
    # the stub's own helper alias is not part of the module
    assert public(dir(_core)) == top - {"FloatArray"}
    for cls, declared in members.items():
        have = {
            n for n in dir(getattr(_core, cls))
            if not n.startswith("_") or n in {"__init__", "__reduce__", "__eq__"}
        }
        want = public(declared) | (declared & {"__init__", "__reduce__", "__eq__"})
        # __init__ and __eq__ are on every object; only check the ones the stub declares
        assert want <= have, f"{cls}: stubbed but missing: {sorted(want - have)}"
        missing = public(have) - public(declared)
        assert not missing, f"{cls}: not in the stub: {sorted(missing)}"


def test_the_package_is_marked_typed_and_ships_its_stubs():
    assert (PKG / "py.typed").is_file()
    assert (PKG / "_core.pyi").is_file()


def test_dir_lists_the_api_only():
    names = dir(rampguard)
    for helper in ["Any", "Dict", "Optional", "Sequence", "Union", "os", "annotations"]:
        assert helper not in names, helper
    assert set(rampguard.__all__) <= set(names)
    assert {"__version__", "env", "run", "Scenario", "DEFAULT_PRESET"} <= set(names)


def test_version_is_the_installed_distribution_and_the_command_line_one():
    assert rampguard.__version__ == importlib.metadata.version("rampguard")
    crate, commit = rampguard.CODE_VERSION.split("+")
    assert crate == rampguard.__version__
    line = cli("--version").stdout.strip()
    assert line.startswith(f"rampguard {crate} (commit ")


def test_defaults_are_the_command_lines():
    assert rampguard.DEFAULT_PRESET == "fdi-sensors"
    assert rampguard.presets()[0] == rampguard.DEFAULT_PRESET
    marked = [line for line in cli("presets").stdout.splitlines() if "(default)" in line]
    assert len(marked) == 1 and marked[0].split()[0] == rampguard.DEFAULT_PRESET
    import inspect
    for f in (rampguard.run, rampguard.calibrate):
        assert inspect.signature(f).parameters["scenario"].default == rampguard.DEFAULT_PRESET
    from rampguard.env import RampMeteringEnv
    assert (inspect.signature(RampMeteringEnv).parameters["scenario"].default
            == rampguard.DEFAULT_PRESET)


def test_errors_speak_python_not_the_command_line():
    sc = rampguard.Scenario.preset("fdi")
    with pytest.raises(rampguard.ScenarioError) as e:
        sc.set("numerics.dxx", 1)
    msg = str(e.value)
    assert "--set" not in msg, msg
    assert msg.startswith("cannot set numerics.dxx = 1: "), msg
    assert e.value.problems[0][:2] == ("numerics.dxx", "1")
    with pytest.raises(rampguard.ScenarioError) as e:
        sc.set("modes[id=4].v_f", 30)
    assert "no element of `modes` has id = 4" in str(e.value)
    # near misses are suggested
    with pytest.raises(rampguard.ScenarioError) as e:
        rampguard.Scenario.preset("fdii")
    assert "did you mean `fdi`?" in str(e.value), str(e.value)


def test_the_id_form_of_a_mode_path():
    sc = rampguard.Scenario.preset("fdi")
    sc.set("modes[id=2].v_f", 30.5)
    assert sc.get("modes[1].v_f") == 30.5
    assert sc.get("modes[id=2].v_f") == 30.5
    assert sc.get("modes[id=2].id") == 2


def test_campaign_refusals_name_the_keyword_arguments(tmp_path):
    out = tmp_path / "c"
    fast = ["numerics.dx=10", "numerics.order=1", "numerics.t_end=60", "decision.warmup_s=10",
            "attack.onset_s=30"]
    rampguard.campaign("fdi", out, runs=2, sets=fast)
    with pytest.raises(ValueError) as e:
        rampguard.campaign("fdi", out, runs=2, sets=fast)
    msg = str(e.value)
    assert "--" not in msg and "resume=True" in msg and "force=True" in msg, msg
