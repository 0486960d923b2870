"""Every command of the README and of getting started runs, and every Python example of the docs runs.

Commands are the lines of the ``bash`` blocks (a trailing ``# …`` is a comment).
``cybhand`` commands run as written, in a temporary folder (so their ``--out`` lands
there), with ``CYBHAND_QUICK=1`` (``cybhand reproduce`` then makes a smoke run of
every step). ``make`` targets must exist in the Makefile; ``make run``'s recipe runs as
a ``cybhand`` command. ``python`` blocks of the README and the docs run as scripts,
unless their first line is a ``# not run: …`` comment saying why.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
COMMAND_PAGES = [ROOT / "README.md", ROOT / "docs" / "getting-started.md"]
PYTHON_PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.MULTILINE | re.DOTALL)

pytestmark = pytest.mark.slow


def blocks(path: Path, language: str) -> list[str]:
    return [body for lang, body in BLOCK.findall(path.read_text()) if lang == language]


def commands() -> list[str]:
    """The distinct commands of the README and getting started, in order."""
    found = []
    for page in COMMAND_PAGES:
        for body in blocks(page, "bash"):
            for line in body.splitlines():
                command = re.sub(r"\s+#.*$", "", line).strip()
                if command and not command.startswith("#") and command not in found:
                    found.append(command)
    return found


def make_targets() -> dict[str, list[str]]:
    """Makefile target → its recipe lines."""
    targets, current = {}, None
    for line in (ROOT / "Makefile").read_text().splitlines():
        match = re.match(r"^([\w-]+):", line)
        if match:
            current = targets.setdefault(match.group(1), [])
        elif line.startswith("\t") and current is not None:
            current.append(line.strip())
    return targets


def _env() -> dict:
    return {**os.environ, "CYBHAND_QUICK": "1", "MPLBACKEND": "Agg"}


def _run(argv: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout)


def test_the_pages_have_commands_to_check():
    found = commands()
    assert "make run" in found and "make test" in found
    assert sum(c.startswith(".venv/bin/cybhand") for c in found) >= 8


@pytest.mark.parametrize("command", commands())
def test_command_runs(command, tmp_path):
    words = command.split()
    if words[0] == "make":
        targets = make_targets()
        assert words[1] in targets, f"the Makefile has no target {words[1]!r}"
        if words[1] != "run":
            return  # the others set up, test or build the docs: CI runs them
        recipe = [line for line in targets["run"] if "cybhand" in line]
        assert len(recipe) == 1, targets["run"]
        words = recipe[0].replace("$(BIN)/", ".venv/bin/").split()
    assert words[0] == ".venv/bin/cybhand", f"a command the docs give that this test does not run: {command}"
    result = _run([str(BIN / "cybhand"), *words[1:]], tmp_path, timeout=900)
    assert result.returncode == 0, f"{command}\n{result.stderr[-2000:]}"
    assert "Traceback" not in result.stderr


def python_examples() -> list[tuple[str, str]]:
    found = []
    for page in PYTHON_PAGES:
        for i, body in enumerate(blocks(page, "python")):
            if not body.startswith("# not run:"):
                found.append((f"{page.relative_to(ROOT)}[{i}]", body))
    return found


@pytest.mark.parametrize("name, code", python_examples(), ids=[n for n, _ in python_examples()])
def test_python_example_runs(name, code, tmp_path):
    script = tmp_path / "example.py"
    script.write_text(code)
    result = _run([sys.executable, str(script)], tmp_path, timeout=600)
    assert result.returncode == 0, f"{name}\n{result.stderr[-2000:]}"
