"""The reference pages, as Markdown, from the code that defines what they describe.

Each ``*_page`` function returns one page; ``gen_reference.py`` writes them into the
site at build time, and ``tests/test_docs.py`` checks them against the code. Nothing
here repeats a name, a default or a description that the package declares:

- the command line from the argparse parser of :mod:`cybhand_drake.cli`;
- the scenario keys from the dataclasses of :mod:`cybhand_drake.config` (types,
  defaults, and the descriptions of their docstrings' ``Attributes:`` sections);
- the metrics from :data:`cybhand_drake.metrics.METRICS`;
- the log columns from :func:`cybhand_drake.simulation.logs_frame` on closed loops
  built (not simulated) from shipped scenarios.

A scenario key without a description, or a log column that no group below describes,
is an error that stops the build.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import inspect
import json
import os
import re
from pathlib import Path

import griffe
import yaml

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "cybhand_drake"


# ----------------------------------------------------------------------------------- helpers
def cell(text) -> str:
    """Text fit for a Markdown table cell: one line, pipes escaped."""
    return " ".join(str(text).split()).replace("|", "\\|")


def code(text) -> str:
    """An inline code span (in a table cell: pipes escaped)."""
    text = str(text)
    fence = "``" if "`" in text else "`"
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}".replace("|", "\\|")


_ROLE = re.compile(r":(?:py:)?(?P<role>func|class|mod|data|meth|attr|exc|obj|const):`(?P<target>[^`]+)`")


def roles(text: str, module: str) -> str:
    """Sphinx roles (``:class:`FaultConfig```) as links to the API reference, or code where it has no section.

    A name is taken as written, or else relative to ``module``. Modules, classes and
    functions of the package are linked (the reference renders each of them); other
    names (constants, attributes) stay code, so that no link dangles.
    """
    import importlib

    def link(match: re.Match) -> str:
        target = match["target"].strip()
        shown = target.lstrip("~").lstrip(".")
        if target.startswith("~"):
            shown = shown.split(".")[-1]
        name = target.lstrip("~").lstrip(".")
        for path in (name, f"{module}.{name}"):
            parts = path.split(".")
            if parts[0] != "cybhand_drake" or any(p.startswith("_") for p in parts[1:]):
                continue
            for split in range(len(parts), 0, -1):
                try:
                    obj = importlib.import_module(".".join(parts[:split]))
                except ImportError:
                    continue
                try:
                    for attr in parts[split:]:
                        obj = getattr(obj, attr)
                except AttributeError:
                    break
                if inspect.ismodule(obj):
                    return f"[`{shown}`][{obj.__name__}]"
                if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__doc__:
                    # Where it is defined, under the name it has there (a template system's
                    # class has another __qualname__ than its module's name for it).
                    home = importlib.import_module(obj.__module__)
                    defined = getattr(home, parts[-1], None) is obj
                    return f"[`{shown}`][{obj.__module__}.{parts[-1]}]" if defined else f"`{shown}`"
                break
        return f"`{shown}`"

    return _ROLE.sub(link, text)


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


GENERATED = (
    "!!! info \"Generated\"\n"
    "    This page is generated from {source} at every build of the site; it cannot\n"
    "    disagree with the code.\n"
)


# ------------------------------------------------------------------------------------- API
def public_modules() -> list[tuple[str, Path, bool]]:
    """(dotted name, source file, is a package) of every public module, the package first.

    Public: no part of the dotted name starts with an underscore.
    """
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(relative.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts):
            continue
        found.append((".".join(parts), path, is_package))
    return sorted(found, key=lambda m: (m[0].split("."), not m[2]))


# ------------------------------------------------------------------------------------- CLI
def cybhand_parser() -> argparse.ArgumentParser:
    """The ``cybhand`` parser, as ``cybhand_drake.cli.main`` builds it."""
    from cybhand_drake import cli

    return cli._parser()


def subcommands(parser: argparse.ArgumentParser) -> dict[str, tuple[argparse.ArgumentParser, str]]:
    """Name → (its parser, its one-line help) of every subcommand, in the parser's order."""
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                out[name] = (sub, helps.get(name) or "")
    return out


def _help(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at a fixed width (not the terminal's)."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "96"
    try:
        return parser.format_help().rstrip()
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def _value(action: argparse.Action) -> str:
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return "{" + ",".join(map(str, action.choices)) + "}"
    metavar = action.metavar or (action.dest if not action.option_strings else action.dest.upper())
    if isinstance(metavar, tuple):
        return " ".join(metavar)
    if action.nargs in ("?",):
        return f"[{metavar}]"
    if action.nargs in ("*", "+"):
        return f"{metavar} ..."
    if isinstance(action.nargs, int) and action.nargs > 1:
        return " ".join([metavar] * action.nargs)
    return metavar


def _options_table(parser: argparse.ArgumentParser) -> str:
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)) or action.help == argparse.SUPPRESS:
            continue
        name = ", ".join(action.option_strings) or action.dest
        default = action.default
        shown_default = "" if default in (None, False, argparse.SUPPRESS) or action.nargs == 0 else code(default)
        if action.required and action.option_strings:
            shown_default = "required"
        help_text = (action.help or "") % {"default": default, "prog": parser.prog} if action.help else ""
        rows.append([code(name), code(_value(action)) if _value(action) else "", shown_default, cell(help_text)])
    if not rows:
        return "No options besides `--help`.\n"
    return table(["argument", "value", "default", "what"], rows)


def cli_page() -> str:
    parser = cybhand_parser()
    commands = subcommands(parser)
    out = [
        "# Command line\n",
        GENERATED.format(source="the argparse parser of [`cybhand_drake.cli`][cybhand_drake.cli]"),
        f"{parser.description or ''}\n",
        "Exit status: 0 when the command did what it was asked; 2 for bad input (one\n"
        "`cybhand: error: …` line on stderr, nothing written); 1 for a sweep whose every run\n"
        "failed (its table and report written, each run's reason in the report); 3 for a run that dropped the\n"
        "object or failed numerically (its logs so far written); 128 + the signal's number\n"
        "for a command stopped by SIGINT or SIGTERM.\n",
        "```text\n" + _help(parser) + "\n```\n",
        table(["command", "what"], [[f"[`{name}`](#cybhand-{name})", cell(help_text)] for name, (_, help_text) in commands.items()]),
    ]
    top_options = _options_table(parser)
    if not top_options.startswith("No options"):
        out += ["## Options of `cybhand`\n", top_options]
    for name, (sub, help_text) in commands.items():
        out += [
            f"## cybhand {name} {{#cybhand-{name}}}\n",
            f"{cell(help_text)[:1].upper()}{cell(help_text)[1:]}.\n" if help_text else "",
            "```text\n" + _help(sub) + "\n```\n",
            _options_table(sub),
        ]
    return "\n".join(out)


# -------------------------------------------------------------------------------- scenario
def attribute_descriptions(cls) -> dict[str, str]:
    """Field name → description, from the class docstring's Google-style ``Attributes:`` section."""
    docstring = griffe.Docstring(inspect.cleandoc(cls.__doc__ or ""))
    out = {}
    for section in docstring.parse("google"):
        if section.kind is griffe.DocstringSectionKind.attributes:
            for item in section.value:
                out[item.name] = " ".join(item.description.split())
    return out


def scenario_sections() -> dict[str, type]:
    """Key prefix → dataclass: "" for the top level, then each section, then ``faults[]``."""
    from cybhand_drake.config import FaultConfig, ScenarioConfig

    sections = {"": ScenarioConfig}
    for f in dataclasses.fields(ScenarioConfig):
        if f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(f.default_factory):
            sections[f.name] = f.default_factory
    sections["faults[]"] = FaultConfig
    return sections


def scenario_keys() -> dict[str, dict[str, str]]:
    """Dotted key → {type, default, description} of every scenario setting.

    Raises:
        RuntimeError: a field has no description in its class's ``Attributes:``
            section (the message lists every such field).
    """
    keys, missing = {}, []
    sections = scenario_sections()
    for prefix, cls in sections.items():
        described = attribute_descriptions(cls)
        for f in dataclasses.fields(cls):
            if not prefix and f.name in sections:
                continue  # a section: its own table
            key = f"{prefix}.{f.name}" if prefix else f.name
            if f.name not in described:
                missing.append(f"{cls.__name__}.{f.name} ({key})")
            keys[key] = {
                "type": str(f.type),
                "default": _default(f),
                "description": roles(described.get(f.name, ""), cls.__module__),
                "section": prefix,
            }
    if missing:
        raise RuntimeError(
            "scenario fields without a description in their class's Attributes: section: " + ", ".join(missing)
        )
    return keys


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    return json.dumps(_plain(value), ensure_ascii=False)


def _plain(value):
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


_SECTION_TEXT = {
    "": ("Top level", "The controller, its inputs, and the seed; the sections below are the top level's other keys."),
    "faults[]": (
        "faults",
        "A list; each entry is one fault, from `start` for `duration`. Which settings a fault takes "
        "depends on its kind (`finger`, `force` or `scale`; none for the dropouts).",
    ),
}


def scenario_table(section: str, keys: dict | None = None) -> str:
    """The table of one section's keys: "" for the top level, "plant", …, "faults[]"."""
    keys = scenario_keys() if keys is None else keys
    if section not in scenario_sections():
        raise KeyError(f"no scenario section {section!r}; the sections are {list(scenario_sections())}")
    rows = [
        [code(key), code(entry["type"]), code(entry["default"]) if entry["default"] != "required" else "required",
         cell(entry["description"])]
        for key, entry in keys.items()
        if entry["section"] == section
    ]
    return table(["key", "type", "default", "description"], rows)


def scenario_page() -> str:
    from cybhand_drake import config

    keys = scenario_keys()
    sections = scenario_sections()
    out = [
        "# Scenario keys\n",
        GENERATED.format(source="the dataclasses of [`cybhand_drake.config`][cybhand_drake.config]"),
        "A scenario is a YAML (or JSON) file of these keys, read by `cybhand simulate --config FILE`\n"
        "or `--scenario NAME_OR_FILE` and by [`load_scenario`][cybhand_drake.config.load_scenario].\n"
        "Every key is optional; a missing key takes its default, an unknown key is an error.\n"
        "A file may start from another one with `base: NAME_OR_FILE` (a shipped name below, or a\n"
        "path relative to the file): its own settings then go over the base's, section by section.\n",
        "```yaml\n"
        "base: realistic\ncontroller: neural\ngains:\n  kp: 2000.0        # one value for all six axes, or six\n"
        "simulation:\n  duration: 10.0\nfaults:\n  - {kind: finger_limp, start: 1.0, finger: 2}\n"
        "```\n",
    ]
    for prefix, cls in sections.items():
        title, text = _SECTION_TEXT.get(prefix, (prefix, None))
        summary = (inspect.cleandoc(cls.__doc__ or "").splitlines() or [""])[0]
        qualified = f"{cls.__module__}.{cls.__qualname__}"
        out.append(f"## {title}\n")
        out.append(f"{text or summary} ([`{cls.__name__}`][{qualified}])\n")
        out.append(scenario_table(prefix, keys))
    out.append("### Fault kinds\n")
    out.append(
        table(
            ["kind", "settings besides `start` and `duration`"],
            [[code(kind), ", ".join(code(s) for s in needs) or "none"] for kind, needs in config.FAULT_SETTINGS.items()],
        )
    )
    out += [_shipped_scenarios(), _shipped_studies()]
    return "\n".join(out)


def _first_comments(path: Path) -> str:
    """The comment lines a shipped file starts with, without their ``#``."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[1:].strip())
    return "\n".join(lines).strip()


def _shipped(heading: str, intro: str, shipped: dict[str, str], path_of, key: str) -> str:
    """A section listing shipped files: name, the file's ``key`` value, its description; then each file, collapsed."""
    rows, files = [], []
    for name, description in shipped.items():
        path = path_of(name)
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        value = data.get(key) if isinstance(data, dict) else None
        rows.append([code(name), code(value) if value else "", cell(description)])
        files.append(_collapsed(f"{name}.yaml", path))
    return "\n".join([f"## {heading}\n", intro, table(["name", key, "what"], rows), *files])


def _shipped_scenarios() -> str:
    from cybhand_drake.scenarios import scenario_path, shipped_scenarios

    intro = ("`cybhand scenarios` lists them; `--scenario NAME` and a study's `scenario:` take the name,\n"
             "`base: NAME` starts a file from one. The files are in `cybhand_drake/scenarios/`.\n")  # fmt: skip
    return _shipped("Shipped scenarios", intro, shipped_scenarios(), scenario_path, "base")


def _shipped_studies() -> str:
    from cybhand_drake.studies import shipped_studies
    from cybhand_drake.studies.spec import study_path

    intro = ("`cybhand sweep --list` lists them, `cybhand sweep NAME --out DIR` runs one. The files are in\n"
             "`cybhand_drake/studies/`.\n")  # fmt: skip
    return _shipped("Shipped studies", intro, shipped_studies(), study_path, "scenario")


def _collapsed(title: str, path: Path) -> str:
    body = path.read_text(encoding="utf-8").rstrip()
    indented = "\n".join(("    " + line) if line else "" for line in ["```yaml", *body.splitlines(), "```"])
    return f'??? example "{title}"\n\n{indented}\n'


# --------------------------------------------------------------------------------- metrics
def metrics_table() -> str:
    from cybhand_drake.metrics import METRICS

    return table(["key", "what [unit]"], [[code(key), cell(description)] for key, description in METRICS.items()])


def metrics_page() -> str:
    return "\n".join(
        [
            "# Metrics\n",
            GENERATED.format(source="[`METRICS`][cybhand_drake.metrics.METRICS]"),
            "Every run writes `metrics.json` next to its logs ([`write_results`][cybhand_drake.simulation.write_results]),\n"
            "the same dict as [`SimulationResult.metrics`][cybhand_drake.simulation.SimulationResult]. It is strict\n"
            "JSON: a figure that cannot be had is `null`, and `null_reason` says why. The keys come in\n"
            "this order; a key marked *only …* is there only then. A study's table has every one of\n"
            "them as a column, one row per run.\n",
            metrics_table(),
        ]
    )


# ------------------------------------------------------------------------------------ logs
#: Log signal (a column name with its joint, finger, axis or angle replaced by a
#: placeholder, without the unit) → (group, description). A column that matches none
#: is an error: describe it here.
LOG_SIGNALS = {
    "t": ("Time", "simulated time of the sample; one sample every simulation.log_period"),
    "p_WO_{axis}": ("Object", "the object's true position (centre of mass) in the world frame W"),
    "quat_WO_{axis}": ("Object", "the object's true orientation, a unit quaternion (w, x, y, z)"),
    "{angle}": ("Object", "the object's true orientation as roll, pitch, yaw"),
    "v_WO_{axis}": ("Object", "the object's true translational velocity, in W"),
    "w_WO_{axis}": ("Object", "the object's true angular velocity, in W"),
    "p_WO_{axis}_desired": ("Reference", "the desired position of the trajectory"),
    "{angle}_desired": ("Reference", "the desired roll, pitch, yaw"),
    "v_WO_{axis}_desired": ("Reference", "the desired translational velocity"),
    "w_WO_{axis}_desired": ("Reference", "the desired angular velocity"),
    "position_error_{axis}": ("Tracking errors", "desired − true position, per axis"),
    "position_error": ("Tracking errors", "‖desired − true position‖ (its RMS from settle_s on is metrics' rms_position_error_m)"),
    "orientation_error": ("Tracking errors", "angle between the desired and the true orientation"),
    "internal_force_error": ("Tracking errors", "‖P_η φ − φ_cd‖: the true fingertip forces' internal part against the commanded squeeze"),
    "sigma_min_{finger}": ("Contacts", "smallest singular value of the finger's contact-point Jacobian κ_i at the true state: its distance to a singular posture"),
    "q_{joint}": ("Joints", "true joint angle"),
    "q_{joint}_measured": ("Joints", "joint angle as the controller read it (the encoder model's reading; the true angle without sensors)"),
    "qdot_{joint}": ("Joints", "true joint rate"),
    "qdot_{joint}_measured": ("Joints", "joint rate as the controller read it"),
    "tau_{joint}": ("Joints", "torque applied at the joint (after the actuation model and the plant's effort limit)"),
    "tau_{joint}_commanded": ("Joints", "torque the controller commanded"),
    "p_WO_{axis}_measured": ("Object as the controller saw it", "object position the controller read (from its pose source)"),
    "quat_WO_{axis}_measured": ("Object as the controller saw it", "object orientation the controller read, a quaternion (w, x, y, z)"),
    "pose_estimate_error": ("Object as the controller saw it", "‖position read − true position‖ at the instant the controller read it"),
    "rotation_{axis}_estimate_error": ("Object-state filter", "the filter's orientation estimate against the truth: rotation-vector error δθ, in W"),
    "p_WO_{axis}_estimate_error": ("Object-state filter", "the filter's position estimate − the true position"),
    "sigma_rotation_{axis}_estimated": ("Object-state filter", "the filter's standard deviation of its orientation estimate, per axis"),
    "sigma_p_WO_{axis}_estimated": ("Object-state filter", "the filter's standard deviation of its position estimate, per axis"),
    "pose_estimate_nees": ("Object-state filter", "normalised estimation error squared of the pose (6 degrees of freedom)"),
    "object_mass_identified": ("Object-state filter", "the object's mass as identified so far"),
    "object_mass_identified_sd": ("Object-state filter", "standard deviation of the identified mass"),
    "object_com_{axis}_identified": ("Object-state filter", "the object's centre of mass as identified so far, in its frame O"),
    "kinematic_offset_{axis}": ("Object-state filter", "b_p, the estimated offset between the position the hand's kinematics see and the true one"),
    "f_{finger}_{axis}": ("Contacts", "contact force of the fingertip on the object, in W"),
    "f_{finger}_normal": ("Contacts", "the pressing (normal) part of that force"),
    "f_{finger}_tangential": ("Contacts", "the tangential (friction) part of that force"),
    "slip_speed_{finger}": ("Contacts", "slip speed of the contact point over the object"),
    "friction_ratio_{finger}": ("Contacts", "tangential / (μ · normal) while the fingertip presses (NaN when it does not); 1 is the edge of the friction cone"),
}

#: Scenarios whose closed loops the log page reads the columns of: what each adds.
LOG_SCENARIOS = {
    "ideal": "every scenario",
    "realistic": "with the object-state filter (`sensing.object_pose_source: filter`)",
}

_COLUMN = re.compile(r"^(?P<name>.+) \[(?P<unit>[^\]]*)\]$")


@functools.cache
def logged_columns() -> tuple[dict[str, list[str]], list[str]]:
    """Scenario name → the column names of its logs table, from a built (not simulated) closed loop; the joint names.

    :func:`cybhand_drake.simulation.logs_frame` of a fresh context has no rows and every column.
    """
    from cybhand_drake.diagram import build_closed_loop
    from cybhand_drake.scenarios import resolve_scenario
    from cybhand_drake.simulation import logs_frame

    out = {}
    for name in LOG_SCENARIOS:
        loop = build_closed_loop(resolve_scenario(name))
        out[name] = list(logs_frame(loop, loop.diagram.CreateDefaultContext()).columns)
    joints = list(loop.hand.joint_names)
    return out, joints


def _signal(name: str, joints: list[str]) -> tuple[str, dict[str, str]]:
    """The signal of a column name, and what its placeholders stand for."""
    parts = {}
    for joint in sorted(joints, key=len, reverse=True):
        if joint in name:
            name, parts["joint"] = name.replace(joint, "{joint}"), joint
            break
    match = re.search(r"finger_\d", name)
    if match:
        name, parts["finger"] = name.replace(match.group(0), "{finger}"), match.group(0)
    match = re.search(r"(?<=_)[wxyz](?=_|$)", name)
    if match:
        name, parts["axis"] = name[: match.start()] + "{axis}" + name[match.end():], match.group(0)
    match = re.match(r"(roll|pitch|yaw)(?=_|$)", name)
    if match:
        name, parts["angle"] = "{angle}" + name[match.end():], match.group(0)
    return name, parts


def log_signals() -> dict[str, dict]:
    """Signal → {group, description, unit, columns, values (placeholder → its values), scenario}.

    Raises:
        RuntimeError: a column whose signal :data:`LOG_SIGNALS` does not describe, or
            that is not named "name [unit]".
    """
    columns, joints = logged_columns()
    signals, unknown = {}, []
    for scenario, names in columns.items():
        for column in names:
            match = _COLUMN.match(column)
            if not match:
                unknown.append(f"{column!r} (not 'name [unit]')")
                continue
            signal, parts = _signal(match["name"], joints)
            if signal not in LOG_SIGNALS:
                unknown.append(f"{column!r} (signal {signal!r})")
                continue
            entry = signals.setdefault(
                signal,
                {"group": LOG_SIGNALS[signal][0], "description": LOG_SIGNALS[signal][1], "unit": match["unit"],
                 "columns": [], "values": {}, "scenario": scenario},
            )
            if column not in entry["columns"]:
                entry["columns"].append(column)
                for key, value in parts.items():
                    entry["values"].setdefault(key, [])
                    if value not in entry["values"][key]:
                        entry["values"][key].append(value)
    if unknown:
        raise RuntimeError("log columns that docs/scripts/reference.py LOG_SIGNALS does not describe: " + ", ".join(unknown))
    return signals


def logs_table(group: str, signals: dict | None = None) -> str:
    """The table of one group of log signals ("Object", "Joints", "Contacts", …)."""
    signals = log_signals() if signals is None else signals
    rows = [
        [code(f"{signal} [{entry['unit']}]"), str(len(entry["columns"])), cell(entry["description"])]
        for signal, entry in signals.items()
        if entry["group"] == group
    ]
    if not rows:
        raise KeyError(f"no log group {group!r}; the groups are {sorted({e['group'] for e in signals.values()})}")
    return table(["column", "columns", "what"], rows)


def logs_page() -> str:
    signals = log_signals()
    placeholders = {}
    for entry in signals.values():
        for key, values in entry["values"].items():
            known = placeholders.setdefault(key, [])
            known += [v for v in values if v not in known]
    if "axis" in placeholders:  # w only for the quaternions' first component
        placeholders["axis"] = sorted(placeholders["axis"], key="wxyz".index)
    out = [
        "# Log columns\n",
        GENERATED.format(
            source="the closed loops of the `ideal` and `realistic` scenarios (built, not simulated: the columns of\n"
            "    [`logs_frame`][cybhand_drake.simulation.logs_frame] on a fresh context)"
        ),
        "`logs.csv` and `logs.parquet` (and [`SimulationResult.logs`][cybhand_drake.simulation.SimulationResult])\n"
        "hold one row per log sample (every `simulation.log_period`, 5 ms by default) and one column per\n"
        "signal, named `signal [unit]`. A placeholder in braces stands for each of:\n",
        table(
            ["placeholder", "values"],
            [[code("{" + key + "}"), ", ".join(code(v) for v in values)] for key, values in placeholders.items()],
        ),
        "Columns a script logs itself ([`ClosedLoop.log_port`][cybhand_drake.diagram.ClosedLoop.log_port]) come after these.\n",
    ]
    groups: dict[str, list] = {}
    for signal, entry in signals.items():
        groups.setdefault(entry["group"], []).append((signal, entry))
    for group, entries in groups.items():
        out.append(f"## {group}\n")
        scenarios = {entry["scenario"] for _, entry in entries}
        out.append(f"In the logs of {' and '.join(LOG_SCENARIOS[s] for s in sorted(scenarios))}.\n")
        out.append(logs_table(group, signals))
    total = {scenario: len(names) for scenario, names in logged_columns()[0].items()}
    out.append(
        "Columns in all: " + ", ".join(f"{n} in the `{scenario}` scenario's logs" for scenario, n in total.items()) + ".\n"
    )
    return "\n".join(out)


# ------------------------------------------------------------------ tables in other pages
#: A line of a page that the build replaces with a generated table: ``<!-- reference: KIND ARGS -->``.
INCLUDE = re.compile(r"^<!-- reference: (?P<kind>[a-z-]+)(?: (?P<argument>.*?))? -->$", re.MULTILINE)


def _include(kind: str, argument: str | None) -> str:
    if kind == "scenario":  # <!-- reference: scenario sensing -->; "top" for the top level
        return scenario_table("" if argument in (None, "top") else argument)
    if kind == "metrics":  # <!-- reference: metrics -->
        return metrics_table()
    if kind == "logs":  # <!-- reference: logs Contacts -->
        return logs_table(argument or "")
    if kind == "cli":  # <!-- reference: cli simulate --> (its options table)
        commands = subcommands(cybhand_parser())
        if argument not in commands:
            raise KeyError(f"no cybhand command {argument!r}; the commands are {list(commands)}")
        return _options_table(commands[argument][0])
    if kind == "results":  # <!-- reference: results faults --> (docs/scripts/results.py)
        import results

        return results.table(argument or "")
    raise KeyError(f"unknown include {kind!r}: scenario SECTION, metrics, logs GROUP, cli COMMAND or results TABLE")


def expand_includes(text: str, page: str) -> str:
    """``text`` with every ``<!-- reference: … -->`` line replaced by its table.

    Raises:
        RuntimeError: an include names no section, group or command (the message names the page).
    """

    def replace(match: re.Match) -> str:
        try:
            return _include(match["kind"], match["argument"])
        except KeyError as err:
            raise RuntimeError(f"{page}: {match.group(0)}: {err.args[0]}") from None

    return INCLUDE.sub(replace, text)


# --------------------------------------------------------------------------------- systems
#: The loops whose systems the systems page shows: label → scenario changes (every system of the package is in one).
SYSTEM_LOOPS = {
    "ideal": {},
    "realistic": {"base": "realistic"},
    "fingertip estimate": {"base": "realistic", "sensing": {"object_pose_source": "fingertips", "identify_object": False}},
    "neural, pushed": {"controller": "neural", "faults": [{"kind": "push", "start": 1.0, "duration": 0.1, "force": [0.5, 0.0, 0.0]}]},
    "realistic, network in the filter": {"base": "realistic", "sensing": {"filter_kinematics": "network"}},
}


def _port_units(doc: str, name: str) -> str:
    """The size and unit a system's docstring gives a port (``name`` (size) [unit]), or "" where it gives none."""
    found = re.search(r"``" + re.escape(name) + r"``\s*(\([^)]*\))?\s*(\[[^\]]+\])?", doc)
    if not found:
        return ""
    return " ".join(part for part in found.groups() if part)


def _systems() -> dict[str, tuple[object, str]]:
    """Class name → (an instance from one of :data:`SYSTEM_LOOPS`, that loop's label), for the package's Drake systems."""
    from cybhand_drake.config import ScenarioConfig
    from cybhand_drake.diagram import build_closed_loop
    from cybhand_drake.scenarios import resolve_scenario

    found = {}
    for label, changes in SYSTEM_LOOPS.items():
        changes = dict(changes)
        base = changes.pop("base", None)
        data = (resolve_scenario(base) if base else ScenarioConfig()).to_dict()
        for key, value in changes.items():
            data[key] = data[key] | value if isinstance(value, dict) and isinstance(data.get(key), dict) else value
        loop = build_closed_loop(ScenarioConfig.from_dict(data))
        for system in loop.diagram.GetSystems():
            cls = type(system)
            if cls.__module__.startswith("cybhand_drake") and cls.__name__ not in found:
                found[cls.__name__] = (system, label)
    return found


def systems_page() -> str:
    """Every Drake system of the package as a class: what it is, its constructor's arguments, and its ports as built."""
    lines = ["# Drake systems\n", GENERATED.format(source="the systems themselves, as the default loops build them"),
             "Each system of the package is a Drake `LeafSystem` template (`Name_[T]` for T in float, AutoDiffXd;\n"
             "`Name` is `Name_[None]`, the float one), but `JointOdometry`, which is float only (a loop with it is\n"
             "not linearised). Its ports are listed as the loop named beside it builds\n"
             "them for the default hand: their sizes follow the hand (F fingers, n joints). The unit is the\n"
             "docstring's.\n"]  # fmt: skip
    from pydrake.systems.framework import PortDataType

    def row(kind: str, port) -> list[str]:
        abstract = port.get_data_type() == PortDataType.kAbstractValued
        return [kind, code(port.get_name()), "abstract" if abstract else str(port.size()), cell(roles(_port_units(doc, port.get_name()), module))]

    for name, (system, label) in sorted(_systems().items(), key=lambda item: (type(item[1][0]).__module__, item[0])):
        cls = type(system)
        module = cls.__module__
        public = re.split(r"_(?:\[|𝓣)", name)[0]
        doc = inspect.getdoc(cls) or ""
        summary, _, rest = doc.partition("\n\n")
        args = rest.split("Args:", 1)[1].strip("\n") if "Args:" in rest else ""
        items = []  # "name: text" at the section's indentation starts an argument; deeper lines continue it
        for line in inspect.cleandoc(args.split("\n\n", 1)[0]).splitlines() if args else []:
            if re.match(r"\w+:\s", line):  # "name: text" (an identifier, then its colon)
                items.append(line.strip())
            elif items:
                items[-1] += " " + line.strip()
        rows = [row("input", system.get_input_port(i)) for i in range(system.num_input_ports())]
        rows += [row("output", system.get_output_port(i)) for i in range(system.num_output_ports())]
        page = "/".join(module.split(".")[1:]) + ".md"
        lines += [f"## `{public}`\n", f"`{module}` · in the *{label}* loop · [API](api/{page})\n",
                  roles(summary.replace("\n", " "), module) + "\n"]  # fmt: skip
        if items:
            lines += ["Constructor arguments:\n"] + [f"- `{item.split(':', 1)[0]}`:{roles(item.split(':', 1)[1], module)}" for item in items] + [""]
        lines.append(table(["port", "name", "size", "size and unit (docstring)"], rows))
    return "\n".join(lines)
