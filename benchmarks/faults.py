"""Every shipped fault scenario, with and without its fault, and when three fingers are enough.

Runs each shipped ``fault_*`` scenario (seed 0, the paper's trajectory, 2 s, the fault
at 0.5 s) as shipped and with its ``faults`` list emptied, plus two harder variants
(encoders frozen 0.2 s, a 2 N push), and then the limp finger with the friction or the
squeeze changed. Errors are after ``settle_s``. Writes ``OUT/faults.json``; the
documentation's tables are drawn from it by :func:`table` and :func:`three_fingers_table`.

    python benchmarks/faults.py [--out bench-results]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from cybhand_drake.atomic import write_json
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.scenarios import resolve_scenario, shipped_scenarios
from cybhand_drake.simulation import environment, simulate

#: The metrics a row keeps.
KEYS = ("status", "message", "rms_position_error_m", "max_position_error_m", "max_orientation_error_rad",
        "min_active_contacts", "max_friction_ratio")  # fmt: skip


def _with_fault(name: str, **change):
    """The shipped scenario NAME with its one fault's fields changed."""
    config = resolve_scenario(name)
    return dataclasses.replace(config, faults=(dataclasses.replace(config.faults[0], **change),))


def cases() -> list[tuple[str, str, object]]:
    """(label, scenario name, config) of every fault case: the shipped ones, then the variants."""
    shipped = [(name, name, resolve_scenario(name)) for name in sorted(shipped_scenarios()) if name.startswith("fault_")]
    return shipped + [
        ("encoders frozen 0.2 s", "fault_encoder_dropout", _with_fault("fault_encoder_dropout", duration=0.2)),
        ("2 N push along +y, 0.1 s", "fault_push", _with_fault("fault_push", force=(0.0, 2.0, 0.0))),
    ]


def three_finger_cases() -> list[tuple[str, object]]:
    """(label, config) of the limp finger with the friction scaled or the squeeze changed."""
    limp = resolve_scenario("fault_finger_limp")
    rows = [(f"friction ×{s}", dataclasses.replace(limp, uncertainty=dataclasses.replace(limp.uncertainty, friction_scale=s)))
            for s in (1.5, 1.0, 0.7, 0.5, 0.4, 0.3)]  # fmt: skip
    rows += [(f"squeeze {f:g} N", dataclasses.replace(limp, grasp=dataclasses.replace(limp.grasp, squeeze_force=f)))
             for f in (1.0, 4.0)]  # fmt: skip
    return rows


def _metrics(config) -> dict:
    result = simulate(build_closed_loop(config))
    return {k: result.metrics.get(k) for k in KEYS}


def run() -> dict:
    """Every case's metrics, with the same scenario's metrics without its faults."""
    rows = []
    for label, scenario, config in cases():
        rows.append({"case": label, "scenario": scenario, "fault": [dataclasses.asdict(f) for f in config.faults],
                     "with": _metrics(config), "without": _metrics(dataclasses.replace(config, faults=()))})  # fmt: skip
        print(label, rows[-1]["with"]["status"], flush=True)
    three = [{"case": label, "metrics": _metrics(config)} for label, config in three_finger_cases()]
    return {"faults": rows, "three_fingers": three, "environment": environment()}


def _outcome(m: dict) -> str:
    if m["status"] == "ok":
        return "held"
    return f"**{m['status']}**: {m['message']}"


def _um(v) -> str:
    """A length [m] in µm, or in mm from 1 mm on."""
    if v is None:
        return "–"
    return f"{v * 1e6:.3g} µm" if v < 1e-3 else f"{v * 1e3:.3g} mm"


def table(result: dict) -> str:
    """Markdown: one row per fault case, beside the same scenario without it."""
    lines = ["| case | outcome | RMS / max position error | max orientation error | contacts, max friction ratio | without the fault: RMS / max, max orientation |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for r in result["faults"]:
        m, w = r["with"], r["without"]
        lines.append(f"| `{r['case']}` | {_outcome(m)} | {_um(m['rms_position_error_m'])} / {_um(m['max_position_error_m'])} | "
                     f"{m['max_orientation_error_rad'] * 1e3:.3g} mrad | {m['min_active_contacts']}, {m['max_friction_ratio']:.2f} | "
                     f"{_um(w['rms_position_error_m'])} / {_um(w['max_position_error_m'])}, {w['max_orientation_error_rad'] * 1e3:.3g} mrad |")  # fmt: skip
    return "\n".join(lines)


def three_fingers_table(result: dict) -> str:
    """Markdown: the limp finger's case with the friction or the squeeze changed."""
    lines = ["| finger 2 limp from 0.5 s, with | outcome | max position error | contacts, max friction ratio |", "|---|---|---|---|"]
    for r in result["three_fingers"]:
        m = r["metrics"]
        lines.append(f"| {r['case']} | {_outcome(m)} | {_um(m['max_position_error_m'])} | {m['min_active_contacts']}, {m['max_friction_ratio']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-results")
    args = parser.parse_args()
    result = run()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    write_json(Path(args.out) / "faults.json", result)
    print(table(result))
    print(three_fingers_table(result))


if __name__ == "__main__":
    main()
