"""A study's table summarised: summary.parquet/csv, figures and report.md.

Grasp kept means the run ended with status ``ok`` (the object neither dropped nor the
simulation failed, and the run did not raise). Rates come with 95 % Wilson score
intervals; the parameters are ranked by the Spearman rank correlation of the metric
(over the runs that kept the grasp) and of grasp kept (0/1, over every completed
run) with each swept value, with 95 % intervals from Fisher's z (σ = 1.03/√(n − 3),
Fieller, Hartley and Pearson's variance for Spearman's ρ).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from cybhand_drake.errors import ResultsError
from cybhand_drake.figures import DPI
from cybhand_drake.studies.dataset import read_runs
from cybhand_drake.studies.engine import SPEC_FILE
from cybhand_drake.studies.spec import spec_metrics

__all__ = [
    "Z95", "MIN_RANKED", "wilson_interval", "kept_rates", "parameter_ranking", "summarise", "heatmap_figure", "kept_rate_figure",
    "quantile_figure", "parameter_figure", "ranking_figure", "grid_table", "kept_range_table", "write_report",
]  # fmt: skip

#: The two-sided 95 % normal quantile.
Z95 = 1.959963984540054
#: Fewest runs for which the Fisher-z interval of a rank correlation is given (the approximation needs ~10).
MIN_RANKED = 10


def wilson_interval(kept: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a rate of ``kept`` out of ``runs`` (NaN, NaN for no runs)."""
    if runs == 0:
        return float("nan"), float("nan")
    p = kept / runs
    centre = (p + z * z / (2 * runs)) / (1 + z * z / runs)
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / (1 + z * z / runs)
    # At p = 0 or 1 a bound is exactly 0 or 1 (centre ∓ half rounds to a hair inside it).
    low = 0.0 if kept == 0 else max(0.0, centre - half)
    high = 1.0 if kept == runs else min(1.0, centre + half)
    return low, high


def kept_rates(table: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Runs, counts of each status and the kept-grasp rate with its 95 % Wilson interval, per group of ``by``."""
    rows = []
    for group, runs in table.groupby(by, sort=True, dropna=False):
        group = group if isinstance(group, tuple) else (group,)
        counts = runs["status"].value_counts()
        kept = int(counts.get("ok", 0))
        low, high = wilson_interval(kept, len(runs))
        rows.append({**dict(zip(by, group)), "runs": len(runs), "ok": kept,
                     "object_dropped": int(counts.get("object_dropped", 0)),
                     "simulation_failed": int(counts.get("simulation_failed", 0)), "failed": int(counts.get("failed", 0)),
                     "kept_rate": kept / len(runs), "kept_rate_low95": low, "kept_rate_high95": high})
    return pd.DataFrame(rows)


def _spearman(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Spearman's ρ and its 95 % Fisher-z interval (NaN where undefined: constant values, or an interval of fewer than MIN_RANKED runs)."""
    from scipy.stats import spearmanr

    n = len(x)
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan"), float("nan"), float("nan")
    rho = float(spearmanr(x, y).statistic)
    if n < MIN_RANKED:
        return rho, float("nan"), float("nan")
    z, half = math.atanh(min(max(rho, -0.999999), 0.999999)), Z95 * 1.03 / math.sqrt(n - 3)
    return rho, math.tanh(z - half), math.tanh(z + half)


def parameter_ranking(table: pd.DataFrame, keys: list[str], metric: str) -> pd.DataFrame:
    """Each numeric swept key's effect, per controller, largest first.

    Returns:
        one row per (controller, key): runs, Spearman ρ of ``metric`` (runs that kept
        the grasp) and of grasp kept (completed runs) with the key, 95 % intervals,
        sorted by the larger |ρ| within each controller.
    """
    rows = []
    for controller, runs in table.groupby("controller", sort=True):
        completed = runs[runs["status"] != "failed"]
        kept = completed[completed["status"] == "ok"]
        for key in keys:
            if key not in runs or not pd.api.types.is_numeric_dtype(runs[key]):
                continue
            values = kept[[key, metric]].dropna() if metric in kept else pd.DataFrame(columns=[key, metric])
            rho, low, high = _spearman(values[key].to_numpy(float), values[metric].to_numpy(float))
            kept_rho, kept_low, kept_high = _spearman(completed[key].to_numpy(float), (completed["status"] == "ok").to_numpy(float))
            rows.append({"controller": controller, "key": key, "runs": len(values), "rho_metric": rho,
                         "rho_metric_low95": low, "rho_metric_high95": high, "completed_runs": len(completed),
                         "rho_kept": kept_rho, "rho_kept_low95": kept_low, "rho_kept_high95": kept_high})
    ranking = pd.DataFrame(rows)
    if ranking.empty:
        return ranking
    ranking = ranking[ranking[["rho_metric", "rho_kept"]].notna().any(axis=1)]
    ranking["effect"] = ranking[["rho_metric", "rho_kept"]].abs().max(axis=1)
    return ranking.sort_values(["controller", "effect"], ascending=[True, False], na_position="last").reset_index(drop=True)


def summarise(table: pd.DataFrame, grid_keys: list[str], metrics: list[str]) -> pd.DataFrame:
    """Per controller and grid cell: status counts, kept-grasp rate (Wilson 95 %) and each metric's quantiles over kept runs."""
    by = ["controller", *grid_keys]
    summary = kept_rates(table, by)
    quantiles = []
    for group, runs in table.groupby(by, sort=True, dropna=False):
        row = {}
        for metric in metrics:
            values = runs.loc[runs["status"] == "ok", metric].dropna() if metric in runs else pd.Series(dtype=float)
            row |= {f"{metric}_median": values.median(), f"{metric}_q05": values.quantile(0.05),
                    f"{metric}_q95": values.quantile(0.95), f"{metric}_max": values.max()}
        quantiles.append(row)
    return pd.concat([summary, pd.DataFrame(quantiles)], axis=1)


def _label(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


_NUMBER = re.compile(r"(\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")


def _natural(value) -> tuple:
    """Sort key of a swept value: the numbers in a string compare as numbers ("sphere:0.1" after "sphere:0.09")."""
    parts = _NUMBER.split(value) if isinstance(value, str) else [value]
    return tuple((0, float(p), "") if not isinstance(p, str) or _NUMBER.fullmatch(p) else (1, 0.0, p) for p in parts if p != "")


def heatmap_figure(table: pd.DataFrame, x: str, y: str, value: str, controller: str, *, title: str = "") -> Figure:
    """A metric (median over the cell's kept runs) or ``"kept_rate"`` over two swept keys, for one controller.

    Cells without a kept run say why (dropped, failed: the message's first word).
    """
    runs = table[table["controller"] == controller]
    xs, ys = sorted(runs[x].unique()), sorted(runs[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    notes = {}
    for (vx, vy), cell in runs.groupby([x, y]):
        i, j = ys.index(vy), xs.index(vx)
        ok = cell[cell["status"] == "ok"]
        if value == "kept_rate":
            grid[i, j] = len(ok) / len(cell)
        elif len(ok):
            grid[i, j] = ok[value].median()
        if not len(ok):
            statuses = cell["status"].value_counts()
            notes[i, j] = "unreachable" if cell["error"].fillna("").str.startswith("GraspError").all() else statuses.index[0].replace("_", " ")
    fig = Figure(figsize=(1.3 * len(xs) + 3, 0.7 * len(ys) + 2.2), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    finite = grid[np.isfinite(grid)]
    positive = value != "kept_rate" and finite.size and finite.min() > 0 and finite.max() > 10 * finite.min()
    norm = LogNorm(finite.min(), finite.max()) if positive else (Normalize(0, 1) if value == "kept_rate" else None)
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis" if value != "kept_rate" else "RdYlGn", norm=norm)
    ax.set_facecolor("0.85")
    for i in range(len(ys)):
        for j in range(len(xs)):
            # The value, and below it why a cell kept no grasp (a kept-rate cell's 0 shows the colour too).
            if np.isfinite(grid[i, j]):
                ax.text(j, i + (0.15 if (i, j) in notes else 0.0), f"{grid[i, j]:.2g}", ha="center", va="center",
                        fontsize=7, color="w")  # fmt: skip
            if (i, j) in notes:
                ax.text(j, i - (0.15 if np.isfinite(grid[i, j]) else 0.0), notes[(i, j)], ha="center", va="center",
                        fontsize=7, color="0.15")  # fmt: skip
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(image, ax=ax, label="grasp kept (share of runs)" if value == "kept_rate" else f"{value} (median of kept runs)")
    ax.set_title(title or f"{value}, {controller}", fontsize=9)
    return fig


def kept_rate_figure(rates: pd.DataFrame, *, title: str = "") -> Figure:
    """Kept-grasp rate per controller with its 95 % Wilson interval (a row of :func:`kept_rates` per controller)."""
    fig = Figure(figsize=(4 + 0.6 * len(rates), 3.5), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(rates))
    rate = rates["kept_rate"].to_numpy()
    ax.bar(x, rate, width=0.6, color="tab:green", alpha=0.7)
    ax.errorbar(x, rate, yerr=[rate - rates["kept_rate_low95"], rates["kept_rate_high95"] - rate], fmt="none", ecolor="k", capsize=4)
    for xi, (r, n, k) in enumerate(zip(rate, rates["runs"], rates["ok"])):
        ax.text(xi, 0.03, f"{k}/{n}", ha="center", fontsize=8)
    ax.set_xticks(x, rates["controller"])
    ax.set_xlim(-0.8, len(rates) - 0.2)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("grasp kept (95 % Wilson interval)")
    ax.set_title(title, fontsize=9)
    return fig


def quantile_figure(table: pd.DataFrame, metric: str, *, title: str = "") -> Figure:
    """The metric's distribution over the kept runs, per controller: box (quartiles), whiskers 5–95 %, median."""
    kept = table[(table["status"] == "ok") & table[metric].notna()] if metric in table else table.iloc[:0]
    controllers = sorted(table["controller"].unique())
    fig = Figure(figsize=(4 + 0.6 * len(controllers), 3.5), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    data = [kept.loc[kept["controller"] == c, metric].to_numpy(float) for c in controllers]
    ax.boxplot([d if len(d) else [np.nan] for d in data], whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(controllers) + 1), [f"{c}\n(n={len(d)})" for c, d in zip(controllers, data)])
    if len(kept) and kept[metric].min() > 0:
        ax.set_yscale("log")
    ax.set_ylabel(f"{metric}, kept runs")
    ax.set_title(title, fontsize=9)
    return fig


def parameter_figure(table: pd.DataFrame, keys: list[str], metric: str, *, title: str = "") -> Figure:
    """The metric against each swept key, one point per kept run, coloured by controller; runs that lost the grasp as crosses at the bottom."""
    keys = [k for k in keys if k in table and pd.api.types.is_numeric_dtype(table[k])]
    fig = Figure(figsize=(3.4 * max(1, len(keys)), 3.2), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, max(1, len(keys)), squeeze=False)[0]
    has_metric = metric in table
    kept = table[(table["status"] == "ok") & table[metric].notna()] if has_metric else table.iloc[:0]
    floor = kept[metric].min() if len(kept) else 0.0
    log = len(kept) and floor > 0
    for ax, key in zip(axes, keys):
        for k, (controller, runs) in enumerate(table.groupby("controller", sort=True)):
            colour = f"C{k}"
            ok = runs[(runs["status"] == "ok") & (runs[metric].notna() if has_metric else False)]
            lost = runs[runs["status"] != "ok"]
            ax.scatter(ok[key], ok[metric], s=10, color=colour, alpha=0.7, label=f"{controller} (kept {len(ok)})")
            if len(lost):
                ax.scatter(lost[key], np.full(len(lost), floor), marker="x", s=16, color=colour, label=f"{controller}: lost {len(lost)}")
        ax.set_xlabel(key)
        if log:
            ax.set_yscale("log")
    axes[0].set_ylabel(metric)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    return fig


def ranking_figure(ranking: pd.DataFrame, *, title: str = "") -> Figure:
    """|Spearman ρ| of the metric and of grasp kept per key and controller, with 95 % intervals."""
    fig = Figure(figsize=(7, 1 + 0.45 * max(1, len(ranking))), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    labels = [f"{r.key} ({r.controller})" for r in ranking.itertuples()]
    y = np.arange(len(ranking))
    for offset, column, colour, name in ((-0.18, "rho_metric", "tab:blue", "metric"), (0.18, "rho_kept", "tab:red", "grasp kept")):
        rho = ranking[column].to_numpy(float)
        err = np.abs(np.vstack([rho - ranking[f"{column}_low95"], ranking[f"{column}_high95"] - rho]))
        ax.barh(y + offset, rho, height=0.34, color=colour, alpha=0.7, xerr=np.nan_to_num(err), capsize=3, label=f"ρ with {name}")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(-1, 1)
    ax.set_xlabel("Spearman ρ (95 % interval)")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return fig


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "_", text).strip("_")


def _markdown_table(frame: pd.DataFrame) -> str:
    def cell(v):
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.3g}"
        return str(v).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def grid_table(summary: pd.DataFrame, x: str, y: str, metric: str, controller: str | None, scale: float = 1.0,
               where: dict | None = None) -> str:  # fmt: skip
    """Markdown: the metric's median over ``y`` (rows) × ``x`` (columns) for one controller, from a study's summary.

    A cell whose runs all stopped early says how (``object_dropped``, ``failed``, …)
    instead; one that kept some of its runs gives the median over those, with the count
    kept. ``scale`` multiplies the metric (1e6 for µm from m). ``controller`` None takes
    every row, for ``x`` or ``y`` "controller": the mappers side by side over one key.
    Values are in increasing order along ``x`` and decreasing down ``y``, the numbers
    in a string compared as numbers. ``where`` keeps the rows whose columns have the
    values it maps them to (``{"grasp.hand": "allegro"}``: one hand of a study over hands).
    """
    rows = summary if controller is None else summary[summary["controller"] == controller]
    for column, value in (where or {}).items():
        rows = rows[rows[column] == value]
    xs, ys = sorted(rows[x].unique(), key=_natural), sorted(rows[y].unique(), key=_natural, reverse=True)
    statuses = ("object_dropped", "simulation_failed", "failed")

    def cell(x_value, y_value) -> str:
        found = rows[(rows[x] == x_value) & (rows[y] == y_value)]
        if found.empty:
            return ""
        r = found.iloc[0]
        if r["ok"] == 0:
            return ", ".join(f"{s}" for s in statuses if r[s]) or "no runs"
        median = f"{r[f'{metric}_median'] * scale:.3g}"
        return median if r["ok"] == r["runs"] else f"{median} ({r['ok']} of {r['runs']} kept)"

    lines = [f"| {y} \\ {x} | " + " | ".join(_label(v) for v in xs) + " |", "|" + "---|" * (len(xs) + 1)]
    lines += [f"| {_label(yv)} | " + " | ".join(cell(xv, yv) for xv in xs) + " |" for yv in ys]
    return "\n".join(lines)


def kept_range_table(summary: pd.DataFrame, key: str, by: tuple[str, ...] = ("controller",)) -> str:
    """Markdown: per group of ``by`` (the controller), the smallest and the largest value of ``key`` at which every run kept the grasp.

    Values in the order of :func:`grid_table`; the cells kept whole are counted, so that
    a range with a gap in it shows.
    """
    head = " | ".join(by)
    lines = [f"| {head} | smallest {key} kept | largest {key} kept | values kept |", "|" + "---|" * (len(by) + 3)]
    for group, rows in summary.groupby(list(by), sort=True):
        kept = sorted(rows.loc[rows["ok"] == rows["runs"], key], key=_natural)
        ends = [_label(kept[0]), _label(kept[-1])] if kept else ["none", "none"]
        names = " | ".join(str(g) for g in (group if isinstance(group, tuple) else (group,)))
        lines.append(f"| {names} | {ends[0]} | {ends[1]} | {len(kept)} of {rows[key].nunique()} |")
    return "\n".join(lines)


def write_report(out_dir: str | Path) -> Path:
    """Summarise a study's folder: ``summary.parquet``, ``summary.csv``, ``ranking.csv``, ``figures/`` and ``report.md``.

    Returns:
        the path of report.md.

    Raises:
        ResultsError: the folder holds no study results.
    """
    out = Path(out_dir)
    table = read_runs(out)
    recorded = yaml.safe_load((out / SPEC_FILE).read_text())
    spec, name, planned = recorded["spec"], recorded["name"], recorded["runs"]
    grid_keys, random_keys = list(spec.get("grid") or {}), list(spec.get("random") or {})
    metrics, seed = spec_metrics(spec), spec.get("seed", 0)
    metric = metrics[0]
    completed = table[table["status"] != "failed"] if len(table) else table
    missing = [m for m in metrics if m not in table]
    if len(completed) and missing:
        columns = sorted(set(completed.dropna(axis=1, how="all").columns) - set(grid_keys + random_keys))
        raise ResultsError(f"metric {missing[0]!r} of the spec is not a column of the runs; they have {columns}")
    for m in missing:  # no run completed (every one refused): its metrics are NaN, and the report says why each failed
        table[m] = np.nan
    for key in grid_keys + random_keys:  # a vector value is one label, so that it groups and plots
        if key in table and table[key].map(lambda v: isinstance(v, (list, np.ndarray))).any():
            table[key] = table[key].map(lambda v: json.dumps([float(x) for x in v]))
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    caption = f"study {name}, seed {seed}, {len(table)} of {planned} runs"

    summary = summarise(table, grid_keys, metrics) if len(table) else pd.DataFrame()
    summary.to_parquet(out / "summary.parquet", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    swept = [k for k in grid_keys + random_keys if k in table and table[k].nunique() > 1]
    ranking = parameter_ranking(table, swept, metric) if len(table) else pd.DataFrame()
    ranking.to_csv(out / "ranking.csv", index=False)

    drawn = []

    def save(fig: Figure, stem: str, what: str) -> None:
        path = figures / f"{stem}.png"
        fig.savefig(path)
        drawn.append((what, path.relative_to(out)))

    if len(table):
        rates = kept_rates(table, ["controller"])
        save(kept_rate_figure(rates, title=caption), "kept_rate", "grasp kept per controller, 95 % Wilson intervals")
        save(quantile_figure(table, metric, title=caption), f"{_slug(metric)}_per_controller",
             f"{metric} per controller (kept runs; box: quartiles, whiskers: 5–95 %)")
        if len(grid_keys) >= 2:
            x, y = grid_keys[0], grid_keys[1]
            for controller in sorted(table["controller"].unique()):
                for value in (metric, "kept_rate"):
                    stem = f"heatmap_{_slug(value)}_{controller}"
                    save(heatmap_figure(table, x, y, value, controller, title=f"{value}, {controller}: {caption}"), stem,
                         f"{value} over {x} × {y}, {controller}")
        plotted = [k for k in swept if pd.api.types.is_numeric_dtype(table[k])]  # a figure has no axis for a name
        if plotted:
            save(parameter_figure(table, plotted, metric, title=caption), f"{_slug(metric)}_vs_parameters",
                 f"{metric} against each numeric swept key")
        if len(ranking):
            save(ranking_figure(ranking, title=caption), "parameter_ranking", "swept keys ranked by Spearman ρ")

    lines = [
        f"# Study `{name}`",
        "",
        f"Seed {seed}; {len(table)} of {planned} runs in the table: "
        + ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "object_dropped", "simulation_failed", "failed"))
        + f". Spec in `{SPEC_FILE}`, one row per run in `runs/` (`pandas.read_parquet(\"runs\")`).",
        "Grasp kept: status `ok`. Rates with 95 % Wilson intervals; the metric's quantiles are over the runs that kept the grasp.",
        "",
        "```yaml",
        yaml.safe_dump(spec, sort_keys=False).strip(),
        "```",
        "",
    ]
    if len(summary):
        lines += [f"## Per controller{' and grid cell' if grid_keys else ''} (`summary.csv`)", "", _markdown_table(summary), ""]
    if len(summary) and len(grid_keys) >= 2:
        for controller in sorted(summary["controller"].unique()):
            lines += [f"## {metric}, median over {grid_keys[1]} × {grid_keys[0]}, {controller}", "",
                      grid_table(summary, grid_keys[0], grid_keys[1], metric, controller), ""]
    if len(summary) and len(grid_keys) == 1:
        key = grid_keys[0]
        for each in metrics:
            lines += [f"## {each}, median per {key} and controller", "", grid_table(summary, "controller", key, each, None), ""]
        lines += [f"## The {key} values at which every run kept the grasp", "", kept_range_table(summary, key), ""]
    if len(ranking):
        columns = ["controller", "key", "runs", "rho_metric", "rho_metric_low95", "rho_metric_high95", "rho_kept", "rho_kept_low95", "rho_kept_high95"]
        lines += ["## Swept keys ranked by effect (`ranking.csv`)", "",
                  f"Spearman ρ of {metric} (kept runs) and of grasp kept (completed runs) with each key, 95 % intervals (Fisher z; from {MIN_RANKED} runs on).", "",
                  _markdown_table(ranking[columns]), ""]
    if drawn:
        lines += ["## Figures", ""] + [f"- {what}: ![{path.stem}]({path.as_posix()})" for what, path in drawn] + [""]
    failed = table[table["status"] == "failed"] if len(table) else table
    if len(failed):
        shown = failed[["run_id", "controller", *[k for k in grid_keys + random_keys if k in failed], "error"]].head(20)
        lines += [f"## Failed runs ({len(failed)}{', first 20' if len(failed) > 20 else ''})", "", _markdown_table(shown), ""]
    warned = table["warnings"].dropna() if "warnings" in table else pd.Series(dtype=str)
    if len(warned):
        counts = warned.str.split("\n").explode().value_counts().head(10)
        lines += [f"## Warnings ({len(warned)} of {len(table)} runs gave one)", "",
                  _markdown_table(pd.DataFrame({"warning": counts.index, "runs": counts.to_numpy()})), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
