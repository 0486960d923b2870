"""A study's spec: its YAML, validated against the scenario, and the runs it expands to.

A spec names a base scenario and says what varies::

    scenario: ideal                       # a shipped scenario or a file (default: ideal)
    set: {simulation.settle_s: 0.5}       # fixed overrides on it
    grid:                                 # the product of every list
      trajectory.amplitude[1]: [0.005, 0.01]
      trajectory.period: [1.0, 5.0]
    random:                               # `samples` draws from the study's seed
      grasp.squeeze_force: {uniform: [1.5, 2.5]}
    samples: 10
    controllers: [analytic, neural]       # crossed with the rest
    duration: 2.0                         # simulation.duration [s]
    seed: 0
    metric: rms_position_error_m          # what the report's figures show (a list: the first; the summary has each)

Keys are dotted paths into :class:`~cybhand_drake.config.ScenarioConfig`
(``section.field``, or ``section.field[i]`` for one element of a vector field). They
are checked against the dataclass fields of the base scenario, so a section the
scenario gains is sweepable with no change here. Every run's scenario is validated
when the spec is expanded, so a bad spec fails before anything runs; a value that
is valid but makes a run fail (an unreachable amplitude) is a failed run, not a
refused spec.

Seeds: the random draws come from ``SeedSequence(seed)``; each scenario point (a
grid cell and sample) gets its own scenario seed, derived from the study's seed and
the point's index. Runs that differ only in their controller share their point, so
the mappers are compared on the same draws.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cybhand_drake.config import CONTROLLERS, ScenarioConfig, read_yaml
from cybhand_drake.errors import ConfigError, shown
from cybhand_drake.scenarios import resolve_scenario
from cybhand_drake.shipped import descriptions, shipped_file

__all__ = ["Study", "Run", "DISTRIBUTIONS", "shipped_studies", "study_path", "load_study", "spec_metrics"]

_HERE = Path(__file__).resolve().parent
#: The most runs one study expands to (a spec beyond it is refused before anything is drawn).
MAX_RUNS = 100_000
#: Top-level keys of a spec.
SPEC_KEYS = ("scenario", "set", "grid", "random", "samples", "controllers", "duration", "seed", "metric")
#: Distributions of ``random`` keys and what their two parameters (or list) are.
DISTRIBUTIONS = {"uniform": "[low, high]", "loguniform": "[low, high], both > 0", "normal": "[mean, sigma]", "choice": "[values...]"}
#: Scenario fields a study does not sweep: the controller is ``controllers``, the seed is derived per run.
_RESERVED = {"controller": "controllers", "seed": "seed"}
_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\.([A-Za-z_][A-Za-z0-9_]*))?(?:\[(\d+)\])?$")


def spec_metrics(spec: dict) -> list[str]:
    """The metrics keys a spec names: its ``metric``, one key or a list (the first is what the figures show)."""
    metric = spec.get("metric", "rms_position_error_m")
    return list(metric) if isinstance(metric, list) else [metric]


def shipped_studies() -> dict[str, str]:
    """Name → one-line description (the file's first comment line) of every shipped study."""
    return descriptions(_HERE)


def study_path(name_or_path: str) -> Path:
    """The file of a shipped study name, or the given path.

    Raises:
        ConfigError: neither a shipped name nor an existing file.
    """
    return shipped_file(_HERE, name_or_path, "study")


@dataclass(frozen=True)
class Run:
    """One closed-loop run of a study, in plain data (what a worker receives).

    Attributes:
        index: position in the study's plan (0, 1, ...).
        point: index of its scenario point (grid cell × sample); runs that differ
            only in their controller share it, and so their seed.
        run_id: digest of ``scenario``: the same scenario is the same run.
        values: dotted key → swept value, plus ``controller`` and ``seed``.
        scenario: the run's complete scenario as a plain dict (``ScenarioConfig.to_dict()``).
    """

    index: int
    point: int
    run_id: str
    values: dict
    scenario: dict

    def columns(self) -> dict:
        """The row columns that identify the run: run_id, index, point and the swept values."""
        return {"run_id": self.run_id, "index": self.index, "point": self.point, **self.values}


@dataclass(frozen=True)
class _Key:
    """A dotted key resolved against the base scenario: where it points and what it takes."""

    text: str
    section: str | None
    name: str
    element: int | None
    default: Any

    def normalise(self, value, where: str):
        """The value in the field's own type (float, int, str, bool or list of floats), or a one-line error."""
        bad = ConfigError(f"{where}: {self.text} takes {_kind(self.default)}, got {shown(value)}")
        try:
            return self._normalised(value, bad)
        except OverflowError:  # an integer beyond any float
            raise bad from None

    def _normalised(self, value, bad: ConfigError):
        d = self.default
        if isinstance(value, str) and isinstance(d, (int, float, tuple)) and not isinstance(d, bool):
            value = _number(value, bad)  # YAML reads 1e4 (no dot) as a string
        if isinstance(d, bool):
            if not isinstance(value, bool):
                raise bad
            return value
        if isinstance(d, (int, float)) and not isinstance(value, bool) and isinstance(value, (int, float)):
            if isinstance(d, int) and not float(value).is_integer():
                raise bad
            return int(value) if isinstance(d, int) else float(value)
        if isinstance(d, tuple):
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return float(value)
            if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return [float(v) for v in value]
            raise bad
        if isinstance(d, str):
            if not isinstance(value, str):
                raise bad
            return value
        # A field whose default is None (an optional file, an optional list) takes any plain
        # value; the scenario's own validation judges it.
        if isinstance(value, bool) or not isinstance(value, (int, float, str, list)):
            raise bad
        return float(value) if isinstance(value, int) else value

    def apply(self, data: dict, value) -> None:
        """Set the value in a scenario dict (``ScenarioConfig.to_dict()`` layout)."""
        holder = data if self.section is None else data[self.section]
        if self.element is None:
            holder[self.name] = value
        else:
            holder[self.name] = list(holder[self.name])
            holder[self.name][self.element] = value


def _number(text: str, error: ConfigError) -> float:
    try:
        return float(text)
    except ValueError:
        raise error from None


def _kind(default) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    if isinstance(default, float):
        return "a number"
    if isinstance(default, tuple):
        return f"a number or a list of {len(default)} numbers"
    if isinstance(default, str):
        return "a string"
    return "a number, a string or a list"


def _resolve_key(text, base: ScenarioConfig, where: str) -> _Key:
    """Resolve a dotted key against the base scenario's dataclass fields, or a one-line error naming it."""
    match = _KEY.match(text) if isinstance(text, str) else None
    if match is None:
        raise ConfigError(f"{where}: {text!r} is not a dotted key like 'trajectory.period' or 'trajectory.amplitude[1]'")
    first, second, element = match.group(1), match.group(2), match.group(3)
    top = {f.name for f in dataclasses.fields(base)}
    if first in _RESERVED and second is None:
        raise ConfigError(f"{where}: {text!r} is not swept by key; the study's {_RESERVED[first]!r} gives it")
    if first not in top:
        raise ConfigError(f"{where}: unknown key {text!r}: the scenario has no {first!r}; it has {sorted(top)}")
    value = getattr(base, first)
    if dataclasses.is_dataclass(value):
        fields = {f.name for f in dataclasses.fields(value)}
        if second is None:
            raise ConfigError(f"{where}: {text!r} is a section; name one of its keys {sorted(fields)}")
        if second not in fields:
            raise ConfigError(f"{where}: unknown key {text!r}: section {first!r} has no {second!r}; it has {sorted(fields)}")
        section, name, default = first, second, getattr(value, second)
    elif second is not None:
        raise ConfigError(f"{where}: unknown key {text!r}: {first!r} is not a section")
    else:
        section, name, default = None, first, value
    if element is not None:
        if not isinstance(default, tuple) or int(element) >= len(default):
            size = f"has {len(default)} elements" if isinstance(default, tuple) else "is not a vector"
            raise ConfigError(f"{where}: {text!r}: {section}.{name} {size}")
        element, default = int(element), default[int(element)]
    return _Key(text=text, section=section, name=name, element=element, default=default)


def _mapping(value, name: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"study spec: {name!r} must be a mapping of dotted keys, got {type(value).__name__}")
    return value


def _two_numbers(args, where: str) -> tuple[float, float]:
    if not (isinstance(args, list) and len(args) == 2 and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)):
        raise ConfigError(f"{where} needs two numbers, got {args!r}")
    a, b = float(args[0]), float(args[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ConfigError(f"{where} needs finite numbers, got {args!r}")
    return a, b


def _distribution(key: _Key, spec, where: str) -> tuple[str, Any]:
    """A checked ``{kind: parameters}`` of a random key."""
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        raise ConfigError(f"{where}: give one of {{{', '.join(f'{k}: {v}' for k, v in DISTRIBUTIONS.items())}}}, got {spec!r}")
    kind, args = next(iter(spec.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ConfigError(f"{where}: choice needs a non-empty list of values, got {args!r}")
        return kind, [key.normalise(v, where) for v in args]
    a, b = _two_numbers(args, f"{where}: {kind}")
    if kind in ("uniform", "loguniform") and not a < b:
        raise ConfigError(f"{where}: {kind} range [{a:g}, {b:g}] is empty (needs low < high)")
    if kind == "loguniform" and a <= 0:
        raise ConfigError(f"{where}: loguniform needs low > 0, got {a:g}")
    if kind == "normal" and b <= 0:
        raise ConfigError(f"{where}: normal needs sigma > 0, got {b:g}")
    if isinstance(key.default, (bool, int, str)):
        raise ConfigError(f"{where}: {kind} draws numbers, but {key.text} takes {_kind(key.default)}")
    return kind, (a, b)


def _draw(kind: str, args, rng: np.random.Generator, n: int) -> list:
    if kind == "uniform":
        return [float(v) for v in rng.uniform(args[0], args[1], n)]
    if kind == "loguniform":
        return [float(v) for v in np.exp(rng.uniform(math.log(args[0]), math.log(args[1]), n))]
    if kind == "normal":
        return [float(v) for v in rng.normal(args[0], args[1], n)]
    return [args[i] for i in rng.integers(0, len(args), n)]


def run_seed(seed: int, point: int) -> int:
    """The scenario seed of a study's scenario point: from the study's seed and the point's index."""
    return int(np.random.SeedSequence(seed, spawn_key=(1, point)).generate_state(1)[0])


def _digest(scenario: dict) -> str:
    return hashlib.sha256(json.dumps(scenario, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Study:
    """A validated study spec.

    Attributes:
        name: the spec's name (a shipped study's name or the file's stem).
        spec: the spec as written (plain data), recorded next to the results.
        runs: every run, in plan order, validated.
    """

    name: str
    spec: dict
    runs: tuple[Run, ...]

    @property
    def grid_keys(self) -> list[str]:
        """The dotted keys of the grid, in spec order."""
        return list(self.spec.get("grid") or {})

    @property
    def random_keys(self) -> list[str]:
        """The dotted keys drawn at random, in spec order."""
        return list(self.spec.get("random") or {})

    @property
    def metric(self) -> str:
        """The metrics key the report's figures show."""
        return self.metrics[0]

    @property
    def metrics(self) -> list[str]:
        """The metrics keys the report's summary gives the quantiles of, the figures' first."""
        return spec_metrics(self.spec)

    @property
    def seed(self) -> int:
        """The study's seed."""
        return int(self.spec.get("seed", 0))

    @classmethod
    def from_spec(cls, spec, name: str = "study") -> "Study":
        """Validate a spec (plain data) and expand it to runs.

        Raises:
            ConfigError: an unknown top-level key, dotted key or study, a value of the
                wrong type, an empty range or list, or a run whose scenario is invalid;
                one line, naming the key.
        """
        try:
            return cls._from_spec(spec, name)
        except OverflowError:  # an integer beyond any float, anywhere in the spec
            raise ConfigError(f"study {name}: a number in the spec is too large for a float") from None

    @classmethod
    def _from_spec(cls, spec, name: str) -> "Study":
        if not isinstance(spec, dict):
            raise ConfigError(f"study {name}: a spec must be a mapping with keys {list(SPEC_KEYS)}")
        unknown = sorted((k for k in spec if k not in SPEC_KEYS), key=repr)  # keys of any type (YAML allows them)
        if unknown:
            raise ConfigError(f"study {name}: unknown key(s) {unknown}; a spec has {list(SPEC_KEYS)}")
        scenario = spec.get("scenario")
        if scenario is not None and not isinstance(scenario, str):
            raise ConfigError(f"study {name}: 'scenario' must be a shipped scenario's name or a file")
        try:
            base_config = resolve_scenario(scenario)
        except ConfigError as err:
            raise ConfigError(f"study {name}: {err}") from None
        base = base_config.to_dict()

        fixed = _mapping(spec.get("set"), "set")
        for text, value in fixed.items():
            key = _resolve_key(text, base_config, f"study {name}: set")
            key.apply(base, key.normalise(value, f"study {name}: set"))
        if "duration" in spec:
            if "simulation.duration" in fixed:
                raise ConfigError(f"study {name}: give 'duration' or set 'simulation.duration', not both")
            duration = spec["duration"]
            if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not duration > 0:
                raise ConfigError(f"study {name}: duration must be a positive number of seconds, got {duration!r}")
            base["simulation"]["duration"] = float(duration)
        base_config = _config(base, f"study {name}: the base scenario")

        grid = _mapping(spec.get("grid"), "grid")
        random = _mapping(spec.get("random"), "random")
        keys = {}
        for section, entries in (("grid", grid), ("random", random)):
            for text in entries:
                if text in keys or text in fixed:
                    raise ConfigError(f"study {name}: {text!r} is given twice (set, grid, random)")
                keys[text] = _resolve_key(text, base_config, f"study {name}: {section}")
        axes = []
        for text, values in grid.items():
            where = f"study {name}: grid {text}"
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{where} needs a non-empty list of values, got {values!r}")
            values = [keys[text].normalise(v, where) for v in values]
            if len({json.dumps(v) for v in values}) != len(values):
                raise ConfigError(f"{where} repeats a value: {values}")
            axes.append(values)
        distributions = {text: _distribution(keys[text], d, f"study {name}: random {text}") for text, d in random.items()}

        samples = spec.get("samples", 1)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise ConfigError(f"study {name}: samples must be a positive integer, got {samples!r}")
        if random and "samples" not in spec:
            raise ConfigError(f"study {name}: random keys need 'samples: N'")
        seed = spec.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"study {name}: seed must be a non-negative integer, got {seed!r}")
        controllers = spec.get("controllers", [base_config.controller])
        if not isinstance(controllers, list) or not controllers:
            raise ConfigError(f"study {name}: controllers must be a non-empty list of {list(CONTROLLERS)}")
        for c in controllers:
            if c not in CONTROLLERS:
                raise ConfigError(f"study {name}: unknown controller {c!r}; expected one of {list(CONTROLLERS)}")
        if len(set(controllers)) != len(controllers):
            raise ConfigError(f"study {name}: controllers repeats one: {controllers}")
        metrics = spec_metrics(spec)
        if not metrics or not all(isinstance(m, str) for m in metrics) or len(set(metrics)) != len(metrics):
            raise ConfigError(f"study {name}: metric must be a metrics key or a list of distinct ones, got {spec.get('metric')!r}")

        total = math.prod(len(a) for a in axes) * samples * len(controllers)
        if total > MAX_RUNS:
            raise ConfigError(f"study {name}: {shown(total)} runs is more than a study takes ({MAX_RUNS}); split it")
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,)))
        draws = {text: _draw(kind, args, rng, samples) for text, (kind, args) in distributions.items()}
        runs = []
        for g, cell in enumerate(itertools.product(*axes)):
            for s in range(samples):
                point = g * samples + s
                values = dict(zip(grid, cell)) | {text: draws[text][s] for text in random}
                for controller in controllers:
                    data = json.loads(json.dumps(base))
                    for text, value in values.items():
                        keys[text].apply(data, value)
                    data["controller"] = controller
                    data["seed"] = run_seed(seed, point)
                    label = ", ".join(f"{k}={v}" for k, v in values.items()) or "the base scenario"
                    config = _config(data, f"study {name}: run {len(runs)} ({label})")
                    if not config.simulation.duration > config.simulation.settle_s:  # simulate would refuse it: say so before any runs
                        raise ConfigError(f"study {name}: run {len(runs)} ({label}) lasts {config.simulation.duration:g} s, not longer than "
                                          f"its settle_s ({config.simulation.settle_s:g} s): it could give no error figure")  # fmt: skip
                    scenario = config.to_dict()
                    runs.append(Run(index=len(runs), point=point, run_id=_digest(scenario),
                                    values={**values, "controller": controller, "seed": config.seed}, scenario=scenario))
        if len({r.run_id for r in runs}) != len(runs):
            raise ConfigError(f"study {name}: two runs have the same scenario")
        return cls(name=name, spec=json.loads(json.dumps(spec)), runs=tuple(runs))


def _config(data: dict, where: str) -> ScenarioConfig:
    try:
        return ScenarioConfig.from_dict(data)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None


def load_study(name_or_path: str) -> Study:
    """Read, validate and expand a shipped study (by name) or a spec file.

    Raises:
        ConfigError: an unknown study, a file that is not YAML, or an invalid spec (see :meth:`Study.from_spec`).
    """
    path = study_path(name_or_path)
    spec = read_yaml(path, "study file")
    return Study.from_spec(spec if spec is not None else {}, name=path.stem)
