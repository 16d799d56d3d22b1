"""Sweep summaries: one flat row per case (CSV, Parquet, JSON) and the sweep's plots.

Rows join the sweep's manifest (axis coordinates, seed) with each case's result file
(status, steps survived, scalar summary values) and a measured vs predicted Q-bar where the
walker's log and theory allow it. Plots: success rate and steps survived against each axis,
the success map over the first two numeric axes (basin of attraction) and measured vs
predicted Q-bar over the sweep; each PNG has its data as JSON beside it (plots.save_figure).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ballwalk_sim.control.rimless_wheel import load_controller_spec
from ballwalk_sim.errors import BallwalkError
from ballwalk_sim.jsonio import write_json_atomic
from ballwalk_sim.params import rimless_wheel as rw
from ballwalk_sim.plots import new_figure, save_figure, subplots
from ballwalk_sim.sim.asano_options import AsanoOptions
from ballwalk_sim.sim.result import OK
from ballwalk_sim.theory.rimless_wheel import analytic
from ballwalk_sim.walkers import REGISTRY

Record = dict[str, Any]


def _results_dir(out_dir: Path) -> Path:
    return Path(out_dir) / "results"


def read_record(path: Path) -> Record | None:
    """A finished result file, or None if missing or not a complete record of that key."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != Path(path).stem or "status" not in data:
        return None
    return data


# --- summary table and plots ----------------------------------------------------------------


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, bool | int | float | str)


def summary_rows(out_dir: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Manifest and one flat row per case (missing results have status 'missing')."""
    out_dir = Path(out_dir)
    manifest = json.loads((out_dir / "sweep.json").read_text())
    rows = []
    for case in manifest["cases"]:
        rec = read_record(_results_dir(out_dir) / f"{case['key']}.json") or {
            "status": "missing",
            "message": "",
            "steps": [],
            "summary": {},
        }
        row: dict[str, Any] = {"index": case["index"], "key": case["key"], "seed": case["seed"]}
        row.update(case["coords"])
        steps = rec.get("steps") or []
        row["status"] = rec["status"]
        row["success"] = rec["status"] == OK
        row["steps_survived"] = len(steps)
        row["message"] = rec.get("message", "")
        for k, v in (rec.get("summary") or {}).items():
            if _scalar(v) and k not in row:
                row[k] = v
        row.update(_derived_metrics(rec, manifest))
        rows.append(row)
    return manifest, rows


def _derived_metrics(rec: Record, manifest: dict[str, Any]) -> dict[str, Any]:
    """Measured vs predicted Q-bar of one case where its log allows it.

    measured: the step-to-step contraction of the pre-impact speed towards its final value,
    lambda = (v-_(k+1) - v*) / (v-_k - v*) (median over the first steps with a clear
    deviation), divided by the rollout's impact ratio (Q-bar = lambda / R-bar, eqs. 31-32).
    predicted: the summary key named in [sweep.compare] (default: 'qbar_analytic' if present).
    """
    out: dict[str, Any] = {}
    compare = manifest.get("compare") or {}
    summary = rec.get("summary") or {}
    measured_key = compare.get("measured")
    if measured_key:
        out["qbar_measured"] = summary.get(measured_key)
    else:
        out["qbar_measured"] = qbar_from_steps(rec.get("steps") or [], summary)
    predicted_key = compare.get("predicted") or "qbar_analytic"
    predicted = summary.get(predicted_key)
    if predicted is None and rec.get("scenario"):
        predicted = predicted_qbar(rec["scenario"])
    out["qbar_predicted"] = predicted
    return out


def predicted_qbar(scenario: dict[str, Any]) -> float | None:
    """The theory's Q-bar for a scenario where the walker has one (rimless wheel: the paper's
    analytic (33) for the nominal model at the scenario's T_set), else None."""
    if scenario.get("walker") != "rimless-wheel" or scenario.get("options", {}).get("passive"):
        return None

    options = AsanoOptions.from_mapping(scenario.get("options", {}))
    try:
        spec = load_controller_spec(
            scenario.get("controller"), scenario.get("controller_overrides"), options.tset
        )
    except BallwalkError:
        return None
    return _rimless_qbar(options.model, spec.tset)


_QBAR_CACHE: dict[tuple[Any, float], float | None] = {}


def _rimless_qbar(model: str | None, tset: float) -> float | None:
    key = (model, float(tset))
    if key not in _QBAR_CACHE:
        p = rw.wheel_params(rw.load(None, model)).point_foot()
        a = analytic(p, float(tset))
        _QBAR_CACHE[key] = a.qbar if a.valid else None
    return _QBAR_CACHE[key]


def qbar_from_steps(
    steps: list[dict[str, Any]], summary: dict[str, Any], min_deviation: float = 2e-3
) -> float | None:
    """Q-bar measured from a rollout's pre-impact speeds (None when it cannot be read).

    min_deviation: the largest early deviation from the limit (rad/s) must exceed this, or
    the ratio of two round-off-sized numbers would be read as a multiplier.
    """
    vm = [s.get("vminus") for s in steps]
    if len(vm) < 6 or any(v is None for v in vm):
        return None
    vm = np.asarray(vm, dtype=float)
    v_star = float(np.mean(vm[-3:]))
    dev = vm - v_star
    scale = float(np.max(np.abs(dev[:-3]))) if len(dev) > 3 else 0.0
    if not math.isfinite(scale) or scale < min_deviation:
        return None  # no clear perturbation to watch decay (e.g. a start on the fixed point)
    ratios = []
    for k in range(len(dev) - 4):
        if abs(dev[k]) > 0.05 * scale and abs(dev[k]) > 1e-9:
            ratios.append(dev[k + 1] / dev[k])
    rbar = summary.get("rbar_mujoco") or summary.get("rbar")
    if not ratios:
        return None
    lam = float(np.median(ratios[:4]))
    if rbar is None:
        vp = [s.get("vplus") for s in steps]
        if any(v is None for v in vp):
            return None
        rbar = float(np.median(np.asarray(vp, dtype=float) / vm))
    return lam / float(rbar) if rbar else None


def write_summary(out_dir: Path, plots: bool = True) -> list[Path]:
    """summary.csv, summary.parquet, summary.json and the plots; returns the paths."""
    out_dir = Path(out_dir)
    manifest, rows = summary_rows(out_dir)
    columns: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns:
                columns.append(k)
    files = []
    csv_path = out_dir / "summary.csv"
    tmp = csv_path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    os.replace(tmp, csv_path)
    files.append(csv_path)
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    write_json_atomic(
        out_dir / "summary.json",
        {
            "name": manifest["name"],
            "walker": manifest["walker"],
            "axes": manifest["axes"],
            "seeds": manifest["seeds"],
            "total": len(rows),
            "status_counts": counts,
            "success_rate": (sum(r["success"] for r in rows) / len(rows)) if rows else None,
            "columns": columns,
            "rows": rows,
        },
    )
    files.append(out_dir / "summary.json")
    parquet = _write_parquet(out_dir / "summary.parquet", rows, columns)
    if parquet:
        files.append(parquet)
    if plots and rows:
        files += write_plots(out_dir, manifest, rows)
    return files


def _write_parquet(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> Path | None:
    try:
        import pyarrow as pa  # heavy; without it the parquet summary is skipped (None)
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and kinds != {int} and kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        data[c] = values
    table = pa.table(data)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


# SI units of the scenario fields a sweep axis can set (plant parameters: the walker's table)
_FIELD_UNITS = {
    "noise_sigma": "N m",
    "push.impulse": "N s",
    "push.step": "-",
    "steps": "-",
    "seed": "-",
    "options.tset": "s",
    "options.speed": "rad/s",
    "options.step_time": "s",
    "init_perturbation.dv_plus": "rad/s",
}


def axis_label(walker: str, axis: dict[str, Any]) -> str:
    """The axis name with its unit, e.g. 'm2 (kg)'; a relative axis is a factor of the
    nominal value; a path whose unit the testbed does not know keeps its bare name."""
    name, path = axis["name"], axis.get("path", axis["name"])
    if axis.get("relative"):
        return f"{name} (x nominal)"
    unit = _FIELD_UNITS.get(path)
    head, _, rest = path.partition(".")
    if unit is None and head in ("params", "nominal") and walker in REGISTRY:
        param = REGISTRY[walker].PARAMETERS.get(rest)
        unit = param.unit if param is not None else None
    return f"{name} ({unit})" if unit else name


def _numeric_axis(values: list[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def write_plots(out_dir: Path, manifest: dict[str, Any], rows: list[dict[str, Any]]) -> list[Path]:
    """Success rate and steps survived vs each axis; 2-D success map; Q-bar measured vs
    predicted. Each PNG has its data as JSON beside it."""

    plots_dir = Path(out_dir) / "plots"
    files = []
    axes = [a["name"] for a in manifest["axes"]]
    labels = {a["name"]: axis_label(manifest.get("walker", ""), a) for a in manifest["axes"]}
    title = manifest["name"]
    for name in axes:
        values = list(dict.fromkeys(r[name] for r in rows))
        xs = list(range(len(values))) if not _numeric_axis(values) else values
        rate, mean_steps, min_steps, max_steps = [], [], [], []
        for v in values:
            sel = [r for r in rows if r[name] == v]
            rate.append(sum(r["success"] for r in sel) / len(sel))
            st = [r["steps_survived"] for r in sel]
            mean_steps.append(float(np.mean(st)))
            min_steps.append(min(st))
            max_steps.append(max(st))
        fig, (ax1, ax2) = _two_panels()
        ax1.plot(xs, rate, "o-")
        ax1.set_ylabel("success rate (-)")
        ax1.set_ylim(-0.05, 1.05)
        ax1.set_title(f"{title}: success vs {name}")
        ax2.plot(xs, mean_steps, "o-", label="mean")
        ax2.fill_between(xs, min_steps, max_steps, alpha=0.25, label="min-max")
        ax2.set_ylabel("steps survived (-)")
        ax2.set_xlabel(labels[name])
        ax2.legend()
        if not _numeric_axis(values):
            ax2.set_xticks(xs, [str(v) for v in values])
        files.append(
            save_figure(
                fig,
                plots_dir / f"success_vs_{_slug(name)}.png",
                {
                    "axis": name,
                    "values": values,
                    "success_rate": rate,
                    "steps_mean": mean_steps,
                    "steps_min": min_steps,
                    "steps_max": max_steps,
                },
            )
        )
    numeric = [n for n in axes if _numeric_axis([r[n] for r in rows])]
    if len(numeric) >= 2:
        files.append(_success_map(plots_dir, title, rows, numeric[0], numeric[1], labels))
        panel = numeric[2] if len(numeric) >= 3 else None
        files.append(_steps_map(plots_dir, title, rows, numeric[0], numeric[1], panel, labels))
    pairs = [
        (r["qbar_predicted"], r["qbar_measured"], r)
        for r in rows
        if isinstance(r.get("qbar_predicted"), int | float)
        and isinstance(r.get("qbar_measured"), int | float)
    ]
    if pairs:
        fig, ax = new_figure()
        pred = [p for p, _, _ in pairs]
        meas = [m for _, m, _ in pairs]
        ax.plot(pred, meas, "o", ms=4, label="cases")
        lo, hi = min(pred + meas), max(pred + meas)
        ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="measured = predicted")
        pred_key = (manifest.get("compare") or {}).get("predicted")
        ax.set_xlabel(
            f"predicted Q-bar ({pred_key})"
            if pred_key
            else "predicted Q-bar (the paper's analytic (33), point feet)"
        )
        ax.set_ylabel("measured Q-bar (-, MuJoCo)")
        ax.set_title(f"{title}: Q-bar over the sweep")
        ax.legend()
        files.append(
            save_figure(
                fig,
                plots_dir / "qbar_measured_vs_predicted.png",
                {
                    "predicted": pred,
                    "measured": meas,
                    "coords": [{n: r[n] for n in axes} for _, _, r in pairs],
                },
            )
        )
    return files


def _two_panels():
    fig, (ax1, ax2) = subplots(2, 1, 6.4, 6.0, sharex=True)
    return fig, (ax1, ax2)


def _success_map(
    plots_dir: Path,
    title: str,
    rows: list[dict[str, Any]],
    xname: str,
    yname: str,
    labels: dict[str, str],
) -> Path:
    """Success rate over two axes (averaged over seeds and other axes): basin of attraction."""
    xs = sorted(set(r[xname] for r in rows))
    ys = sorted(set(r[yname] for r in rows))
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            sel = [r["success"] for r in rows if r[xname] == x and r[yname] == y]
            if sel:
                grid[i, j] = sum(sel) / len(sel)
    fig, ax = new_figure()
    ax.grid(False)
    im = ax.pcolormesh(_edges(xs), _edges(ys), grid, vmin=0, vmax=1, cmap="viridis", shading="flat")
    fig.colorbar(im, ax=ax, label="success rate (-)")
    ax.set_xlabel(labels[xname])
    ax.set_ylabel(labels[yname])
    ax.set_title(f"{title}: basin of attraction")
    return save_figure(
        fig,
        plots_dir / f"map_{_slug(xname)}_x_{_slug(yname)}.png",
        {"x": xname, "y": yname, "x_values": xs, "y_values": ys, "success_rate": grid},
    )


def _steps_map(
    plots_dir: Path,
    title: str,
    rows: list[dict[str, Any]],
    xname: str,
    yname: str,
    panel: str | None,
    labels: dict[str, str],
) -> Path:
    """Mean steps survived over two axes (averaged over seeds and the other axes), one panel
    per value of a third numeric axis ``panel`` where the sweep has one; each cell is labelled
    with its mean."""
    xs = sorted(set(r[xname] for r in rows))
    ys = sorted(set(r[yname] for r in rows))
    zs = sorted(set(r[panel] for r in rows)) if panel else [None]
    grids = np.full((len(zs), len(ys), len(xs)), np.nan)
    for k, z in enumerate(zs):
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                sel = [
                    r["steps_survived"]
                    for r in rows
                    if r[xname] == x and r[yname] == y and (panel is None or r[panel] == z)
                ]
                if sel:
                    grids[k, i, j] = float(np.mean(sel))
    top = max(1.0, float(np.nanmax(grids)) if np.isfinite(grids).any() else 1.0)
    fig, axes = subplots(1, len(zs), 5.0 * len(zs), 4.2, squeeze=False)
    for k, (ax, z) in enumerate(zip(axes[0], zs)):
        ax.grid(False)
        im = ax.pcolormesh(
            _edges(xs), _edges(ys), grids[k], vmin=0, vmax=top, cmap="viridis", shading="flat"
        )
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                v = grids[k, i, j]
                if np.isfinite(v):
                    ink = "k" if v > top / 2 else "w"
                    ax.text(x, y, f"{v:.3g}", ha="center", va="center", color=ink)
        ax.set_xlabel(labels[xname])
        ax.set_ylabel(labels[yname])
        ax.set_title(f"{labels[panel]} = {z:g}" if panel else f"{title}: steps survived")
        fig.colorbar(im, ax=ax, label="steps survived (-, mean)")
    if panel:
        fig.suptitle(f"{title}: steps survived")
    suffix = f"_by_{_slug(panel)}" if panel else ""
    return save_figure(
        fig,
        plots_dir / f"steps_map_{_slug(xname)}_x_{_slug(yname)}{suffix}.png",
        {
            "x": xname,
            "y": yname,
            "panel": panel,
            "x_values": xs,
            "y_values": ys,
            "panel_values": zs,
            "steps_mean": grids,
        },
    )


def _edges(v: list[float]) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")
