"""Hostile files, fuzzed: every damaged or malformed input file is refused in one line, or read if it is valid.

Each target starts from a real, valid file (a saved scenario, the shipped checkpoint, a
small pattern file, a study spec) and damages it: bytes cut, flipped, overwritten, inserted or
deleted, or its contents rebuilt with wrong types, shapes, dtypes, values and nesting.
Every case goes through the library's reader and through ``cybhand``'s ``main()``,
which must either accept it or refuse it with exactly one ``cybhand: error: …``
line, exit status 2, no traceback and nothing written to ``--out``. The step after
the file is read (building the loop, making patterns, training) is replaced by a probe
that stops the command there, so an accepted case costs nothing.

Profiles (``CYBHAND_FUZZ``): ``short`` (default, ``make test``: 50 examples per
target, derandomised) and ``long`` (``make fuzz``: 2,000 per target, random). Each
test prints the number of examples it tried.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import os
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cybhand_drake.cli import EXIT_USAGE, main
from cybhand_drake.config import ScenarioConfig, load_scenario
from cybhand_drake.errors import ConfigError
from cybhand_drake.network import load_checkpoint
from cybhand_drake.learning.patterns import ARRAYS, PatternSet, load_patterns
from cybhand_drake.studies import load_study
from cybhand_drake.systems.neural import default_checkpoint, load_mapper_network

settings.register_profile(
    "short", max_examples=50, derandomize=True, deadline=None, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)  # fmt: skip
settings.register_profile(
    "long", max_examples=2000, deadline=None, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)  # fmt: skip
PROFILE = os.environ.get("CYBHAND_FUZZ", "short")


class Blob:
    """File contents whose repr is short (a failing case is kept on disk, its path in the message)."""

    def __init__(self, data: bytes):
        self.data = data

    def __repr__(self) -> str:
        return f"<{len(self.data)} bytes>"


@st.composite
def _blobs(draw, contents):
    return Blob(draw(contents))


class Accepted(Exception):
    """Raised by the probe that stands in for the work after a file was read: the file was accepted."""


# -- damaging bytes ---------------------------------------------------------------------


@st.composite
def damaged_bytes(draw, original: bytes) -> bytes:
    """``original`` cut short, bit-flipped, overwritten, with bytes inserted or deleted (one to four edits)."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 4))):
        n = len(data)
        edit = draw(st.sampled_from(["truncate", "flip", "overwrite", "insert", "delete"] if n else ["insert"]))
        at = draw(st.integers(0, max(n - 1, 0)))
        if edit == "truncate":
            del data[at:]
        elif edit == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif edit == "overwrite":
            chunk = draw(st.binary(min_size=1, max_size=8))
            data[at : at + len(chunk)] = chunk
        elif edit == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:
            del data[at : at + draw(st.integers(1, 64))]
    return bytes(data)


# -- malformed values -------------------------------------------------------------------

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**3), 10**3),
    st.integers(min_value=10**300).map(lambda v: v * 10**100),  # beyond any float
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e300, -0.0, "", "nan", "inf", "1e-3", "sphere", "neural", "\0", "a\nb"]),
    st.text(max_size=20),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=7) | st.dictionaries(st.one_of(st.text(max_size=12), st.integers(-3, 3)), inner, max_size=5),
    max_leaves=25,
)


#: Stands for a list nested ``depth`` deep until the tree is written as text (no writer recurses that deep).
NEST = "<nested {}>"


def _json_text(tree) -> str:
    """JSON text of ``tree`` (NaN and Infinity allowed), with NEST markers written out as nested lists."""
    text = json.dumps(tree, allow_nan=True)
    for depth in (50, 5000):
        text = text.replace(json.dumps(NEST.format(depth)), "[" * depth + "0" + "]" * depth)
    return text


@st.composite
def replaced(draw, tree):
    """``tree`` (nested dicts and lists) with one node replaced, removed or added to."""
    tree = json.loads(json.dumps(tree))
    paths = list(_paths(tree))
    path = draw(st.sampled_from(paths))
    parent, key = _locate(tree, path)
    edit = draw(st.sampled_from(["replace", "replace", "delete", "add", "nest"]))
    if parent is None:
        return draw(VALUES)
    if edit == "replace":
        parent[key] = draw(VALUES)
    elif edit == "nest":
        parent[key] = NEST.format(draw(st.sampled_from([50, 5000])))
    elif edit == "delete":
        del parent[key]
    elif isinstance(parent, dict):
        parent[draw(st.text(max_size=12))] = draw(VALUES)
    else:
        parent.append(draw(VALUES))
    return tree


def _paths(tree, prefix=()):
    yield prefix
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for key, value in items:
        yield from _paths(value, (*prefix, key))


def _locate(tree, path):
    if not path:
        return None, None
    node = tree
    for key in path[:-1]:
        node = node[key]
    return node, path[-1]


# -- the targets ------------------------------------------------------------------------


@dataclass
class Target:
    """A file reader under attack.

    Attributes:
        suffix: the file's extension.
        files: strategy of the file contents (bytes) given the valid seed files.
        read: the library's reader (returns, or raises ConfigError).
        argv: the command that reads the file, given its path and ``--out``.
        probes: (module attribute, probe) to stand in for the work after the reading.
    """

    suffix: str
    files: Callable
    read: Callable
    argv: Callable
    probes: list


def _scenario_files(seeds):
    return _yaml_files(seeds["scenario.yaml"])


def _yaml_files(text: bytes):
    """A YAML file's bytes damaged, or its tree rebuilt with one node changed (as YAML or JSON)."""
    tree = yaml.safe_load(text)
    dumped = replaced(tree).flatmap(
        lambda t: st.sampled_from([yaml.safe_dump(t, sort_keys=False).encode(), _json_text(t).encode()])
    )
    return st.one_of(damaged_bytes(text), dumped, damaged_bytes(json.dumps(tree).encode()), st.binary(max_size=64), st.text(max_size=80).map(str.encode))


def _npz_bytes(header, arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.array(_json_text(header)) if not isinstance(header, np.ndarray) else header, **arrays)
    return buffer.getvalue()


def _read_seed_npz(data: bytes):
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    return json.loads(str(arrays.pop("header"))), arrays


ARRAY_EDITS = ["dtype", "shape", "scalar", "drop", "add", "values", "object"]


@st.composite
def rebuilt_npz(draw, original: bytes) -> bytes:
    """The npz rebuilt with one array or the header changed: dtype, shape, values, missing, extra, header."""
    header, arrays = _read_seed_npz(original)
    what = draw(st.sampled_from(["header", "array", "array"]))
    if what == "header":
        header = draw(replaced(header))
        if draw(st.booleans()):
            return _npz_bytes(np.array(draw(st.sampled_from([b"bytes", 1.5, "{"]))), arrays)
        return _npz_bytes(header, arrays)
    name = draw(st.sampled_from(sorted(arrays)))
    array = arrays[name]
    edit = draw(st.sampled_from(ARRAY_EDITS))
    if edit == "dtype":
        arrays[name] = array.astype(draw(st.sampled_from(["U8", "S4", "complex128", "float16", "int8", "bool", "uint64"])))
    elif edit == "shape":
        shape = tuple(draw(st.lists(st.integers(0, 13), min_size=1, max_size=3)))
        arrays[name] = np.resize(array, shape)
    elif edit == "scalar":
        arrays[name] = np.array(draw(st.floats(allow_nan=True)))
    elif edit == "drop":
        del arrays[name]
    elif edit == "add":
        arrays[draw(st.text(min_size=1, max_size=8))] = np.zeros(draw(st.integers(0, 5)))
    elif edit == "values":
        flat = array.astype(float).ravel()
        if len(flat):
            flat[draw(st.integers(0, len(flat) - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -1.0, 1e308, 0.5]))
        arrays[name] = flat.reshape(array.shape)
    else:  # an object array: readable only with pickles, which the readers refuse
        arrays[name] = np.array([{"x": 1}, None], dtype=object)
    try:
        return _npz_bytes(header, arrays)
    except ValueError:  # numpy could not write it (a name it refuses): send the original damaged instead
        return original[: len(original) // 2]


def _npz_files(seed_name):
    return lambda seeds: st.one_of(damaged_bytes(seeds[seed_name]), rebuilt_npz(seeds[seed_name]), st.binary(max_size=64))


def _probe_loop(config, **kwargs):
    """Stands in for build_closed_loop: the checkpoint is read as the loop would read it, then stop."""
    if config.controller == "neural":
        load_mapper_network(config.checkpoint, config.grasp)
    raise Accepted


def _probe_work(*args, **kwargs):
    raise Accepted


TARGETS = {
    "scenario": Target(
        suffix=".yaml",
        files=_scenario_files,
        read=load_scenario,
        argv=lambda path, out: ["simulate", "--quiet", "--config", str(path), "--out", str(out)],
        probes=[("cybhand_drake.diagram.build_closed_loop", _probe_loop)],
    ),
    "checkpoint": Target(
        suffix=".npz",
        files=_npz_files("network.npz"),
        read=load_checkpoint,
        argv=lambda path, out: ["simulate", "--quiet", "--controller", "neural", "--checkpoint", str(path), "--out", str(out)],
        probes=[("cybhand_drake.diagram.build_closed_loop", _probe_loop)],
    ),
    "patterns": Target(
        suffix=".npz",
        files=_npz_files("patterns.npz"),
        read=load_patterns,
        # Without --test-data: the held-out set follows the file's own metadata, read too.
        argv=lambda path, out: ["train", "--quiet", "--data", str(path), "--out", str(out)],
        probes=[("cybhand_drake.learning.patterns.generate_patterns", _probe_work), ("cybhand_drake.learning.training.train", _probe_work)],
    ),
    "sweep_spec": Target(
        suffix=".yaml",
        files=lambda seeds: _yaml_files(seeds["study.yaml"]),
        read=load_study,
        argv=lambda path, out: ["sweep", str(path), "--out", str(out), "--quiet"],
        probes=[("cybhand_drake.studies.run_study", _probe_work)],
    ),
}


@pytest.fixture(scope="module")
def seeds(tmp_path_factory) -> dict[str, bytes]:
    """The valid files every target starts from."""
    folder = tmp_path_factory.mktemp("seeds")
    ScenarioConfig(controller="neural").save(folder / "scenario.yaml")
    rng = np.random.default_rng(0)
    rows = 20
    arrays = {k: rng.normal(size=(rows, 12 if c == "n" else c)) if c else np.arange(rows) % 3 for k, (c, _) in ARRAYS.items()}
    PatternSet(arrays, {"seed": 0, "patterns": {"trajectories": 3, "configurations": 5}}).save(folder / "patterns.npz")
    study = {"scenario": "ideal", "set": {"simulation.settle_s": 0.1}, "grid": {"trajectory.period": [2.0, 4.0]},
             "random": {"uncertainty.object_mass_scale": {"uniform": [0.8, 1.2]}}, "samples": 2,
             "controllers": ["analytic", "dls"], "duration": 0.3, "seed": 1}  # fmt: skip
    (folder / "study.yaml").write_text(yaml.safe_dump(study, sort_keys=False))
    return {
        "study.yaml": (folder / "study.yaml").read_bytes(),
        "scenario.yaml": (folder / "scenario.yaml").read_bytes(),
        "network.npz": default_checkpoint().read_bytes(),
        "patterns.npz": (folder / "patterns.npz").read_bytes(),
    }


def test_the_seed_files_are_valid(seeds, tmp_path):
    for name, reader in [("scenario.yaml", load_scenario), ("network.npz", load_checkpoint), ("patterns.npz", load_patterns),
                         ("study.yaml", load_study)]:  # fmt: skip
        (tmp_path / name).write_bytes(seeds[name])
        reader(tmp_path / name)


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_hostile_files_are_refused_in_one_line_or_read(name, seeds, tmp_path, monkeypatch, capsys):
    target = TARGETS[name]
    for attribute, probe in target.probes:
        monkeypatch.setattr(attribute, probe)
    counts = {"tried": 0, "refused": 0, "accepted": 0}
    serial = itertools.count()

    @settings(settings.get_profile(PROFILE))
    @given(content=_blobs(target.files(seeds)))
    def check(content):
        case = tmp_path / f"case{next(serial)}"
        case.mkdir()
        path, out = case / f"input{target.suffix}", case / "out"
        path.write_bytes(content.data)
        counts["tried"] += 1
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # the readers warn of nothing: a numpy warning is a leak too
                target.read(path)
            read = True
        except ConfigError as err:
            assert len(str(err).splitlines()) == 1, (str(err), path)
            read = False
        except Exception as err:
            raise AssertionError(f"{type(err).__name__} from the reader on {path}") from err
        stderr = io.StringIO()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main(target.argv(path, out))
            except Accepted:
                code = None
        lines = stderr.getvalue().splitlines()
        if code is None:
            assert read, "the command accepted what the reader refused"
            assert all(line.startswith("cybhand: warning: ") for line in lines), lines
            counts["accepted"] += 1
        else:
            assert code == EXIT_USAGE and len(lines) == 1 and lines[0].startswith("cybhand: error: "), (code, lines, path)
            assert not out.exists(), f"{out} written"
            counts["refused"] += 1

    check()
    with capsys.disabled():
        print(f"\nfuzz {name}: {counts['tried']} examples tried ({counts['refused']} refused, {counts['accepted']} accepted), 0 tracebacks")
    assert counts["tried"] >= settings.get_profile(PROFILE).max_examples // 2
