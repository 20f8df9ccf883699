"""The examples run: python/examples/*.py, and the code blocks of docs/USER_GUIDE.md's
"Python" section (its ```python blocks, in order, as one script) and "Online monitor" section
(its ```sh blocks, with this checkout's `rampguard` on PATH), each in a fresh directory."""

import os
import re
import subprocess
import sys

import pytest

from conftest import REPO, cli_binary

GUIDE = REPO / "docs" / "USER_GUIDE.md"


def section(title: str) -> str:
    text = GUIDE.read_text()
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start: end if end != -1 else len(text)]


def blocks(text: str, lang: str) -> list:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def run(cmd, cwd, **kw):
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600, **kw)
    assert p.returncode == 0, f"{cmd}: exit {p.returncode}\n{p.stdout}\n{p.stderr}"
    return p.stdout


def test_the_python_section_of_the_user_guide_runs(tmp_path):
    code = blocks(section("Python"), "python")
    assert len(code) >= 5
    script = tmp_path / "guide.py"
    script.write_text("\n".join(code))
    out = run([sys.executable, str(script)], tmp_path)
    assert "numerics.dx" in out and "fdi" in out


def test_the_monitor_section_of_the_user_guide_runs(tmp_path):
    code = blocks(section("Online monitor"), "sh")
    assert len(code) >= 2
    env = {**os.environ, "PATH": f"{cli_binary().parent}{os.pathsep}{os.environ['PATH']}"}
    out = run(["bash", "-euo", "pipefail", "-c", "\n".join(code)], tmp_path, env=env)
    lines = out.splitlines()
    assert any('"event":"raised"' in l for l in lines), out
    assert any('"end":true' in l for l in lines), out
    assert any('"kind":"json"' in l and '"line":2' in l for l in lines), out
    assert any('"field":"sigma"' in l for l in lines), out


@pytest.mark.parametrize(
    "example, args, expect",
    [
        ("baselines.py", ["--episodes", "1"], "proportional"),
        ("live_monitor.py", [], "the batch run's"),
    ],
)
def test_the_examples_run(tmp_path, example, args, expect):
    out = run([sys.executable, str(REPO / "python" / "examples" / example), *args], tmp_path)
    assert expect in out
