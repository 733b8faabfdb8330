"""``DIR/report.md`` and its figures, from the rows of a sweep.

* For a grid: each numeric swept key against the peak hold error [mm], the peak torque [N m] and the funnel
  violations, one line per controller (the mean over the other keys' values, with their range shaded):
  ``figures/over_<key>.png``.
* For any sweep: the peak hold error against the peak torque of every run that did not fail, the Pareto front
  (no other run lower in both) marked: ``figures/pareto.png``.
* The best setting per metric among the runs with 0 funnel violations that did not diverge.
* The runs that diverged or failed, with their messages.

Figures are drawn on Agg canvases (no ``pyplot``) and every file is written atomically.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nsppc.atomic import atomic_write_bytes
from nsppc.sweep.pareto import pareto_front
from nsppc.sweep.spec import SweepSpec

__all__ = ["BEST_METRICS", "best_settings", "write_report"]

#: Metrics of the best-setting table: column, label, scale of the shown value, whether larger is better.
BEST_METRICS: tuple[tuple[str, str, float, bool], ...] = (
    ("peak_hold_error", "peak hold error [mm]", 1e3, False),
    ("peak_hold_rms_error", "peak hold RMS error [mm]", 1e3, False),
    ("peak_final_error", "peak final hold error [mm]", 1e3, False),
    ("max_torque", "peak torque [N m]", 1.0, False),
    ("peak_null_deflection", "peak null deflection [rad]", 1.0, False),
    ("min_funnel_margin", "min funnel margin [-]", 1.0, True),
)
#: The metrics drawn over each swept key: column, axis label, scale.
_OVER_KEY: tuple[tuple[str, str, float], ...] = (
    ("peak_hold_error", "peak hold error [mm]", 1e3),
    ("max_torque", "peak torque [N m]", 1.0),
    ("funnel_violations", "funnel violations [steps]", 1.0),
)


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return None
    return float(value)


def _show(value: Any) -> str:
    """A swept value for the report: numbers to 4 significant digits (the table has them in full)."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _settings(row: dict[str, Any], keys: Sequence[str]) -> str:
    parts = [f"{key} = {_show(row.get(key))}" for key in keys]
    return ", ".join([f"controller {row.get('controller')}", *parts])


def best_settings(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The best row per metric of :data:`BEST_METRICS` among the runs with status ``ok`` and 0 violations.

    Returns:
        Metric column → its best row (metrics that no such row has are left out).
    """
    clean = [r for r in rows if r.get("status") == "ok" and r.get("funnel_violations") == 0]
    best: dict[str, dict[str, Any]] = {}
    for column, _, _, larger in BEST_METRICS:
        scored = [(v, r) for r in clean if (v := _number(r.get(column))) is not None]
        if scored:
            best[column] = (max if larger else min)(scored, key=lambda item: item[0])[1]
    return best


def _png(figure: Any) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def _plot_over_key(rows: Sequence[dict[str, Any]], key: str, path: Path) -> bool:
    """Draw the metrics over one swept key; ``False`` (nothing drawn) unless it has 2 numeric values or more."""
    from matplotlib.figure import Figure

    values = sorted({v for r in rows if (v := _number(r.get(key))) is not None})
    if len(values) < 2:
        return False
    figure = Figure(figsize=(4.0 * len(_OVER_KEY), 3.4), layout="constrained")
    axes = figure.subplots(1, len(_OVER_KEY))
    for ax, (column, label, scale) in zip(axes, _OVER_KEY, strict=True):
        for controller in sorted({str(r.get("controller")) for r in rows}):
            mean, low, high, xs = [], [], [], []
            for x in values:
                ys = [
                    y * scale
                    for r in rows
                    if r.get("controller") == controller and _number(r.get(key)) == x
                    if (y := _number(r.get(column))) is not None
                ]
                if ys:
                    xs.append(x)
                    mean.append(sum(ys) / len(ys))
                    low.append(min(ys))
                    high.append(max(ys))
            if xs:
                ax.plot(xs, mean, marker="o", label=controller)
                ax.fill_between(xs, low, high, alpha=0.2)
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.suptitle(f"over {key} (mean over the other settings, range shaded)", fontsize=10)
    atomic_write_bytes(path, _png(figure))
    return True


def _plot_pareto(rows: Sequence[dict[str, Any]], path: Path) -> list[dict[str, Any]]:
    """Draw peak hold error against peak torque with the Pareto front; return the front's rows."""
    from matplotlib.figure import Figure

    points, kept = [], []
    for r in rows:
        x, y = _number(r.get("max_torque")), _number(r.get("peak_hold_error"))
        if r.get("status") != "error" and x is not None and y is not None:
            points.append((x, y * 1e3))
            kept.append(r)
    front = pareto_front(points)
    figure = Figure(figsize=(6.0, 4.4), layout="constrained")
    ax = figure.subplots()
    for controller in sorted({str(r.get("controller")) for r in kept}):
        chosen = [p for p, r in zip(points, kept, strict=True) if r.get("controller") == controller]
        ax.scatter([p[0] for p in chosen], [p[1] for p in chosen], s=18, alpha=0.7, label=controller)
    ax.plot([points[i][0] for i in front], [points[i][1] for i in front], "k-", lw=1.0)
    ax.scatter(
        [points[i][0] for i in front],
        [points[i][1] for i in front],
        s=60,
        facecolors="none",
        edgecolors="k",
        label="Pareto front",
    )
    ax.set_xlabel("peak torque max |τ| [N m]")
    ax.set_ylabel("peak hold error [mm]")
    ax.grid(alpha=0.3)
    if kept:
        ax.legend(fontsize=8)
    atomic_write_bytes(path, _png(figure))
    return [kept[i] for i in front]


def _fmt(value: Any, scale: float = 1.0) -> str:
    number = _number(value)
    if number is None:
        return "–" if value is None else str(value)
    return f"{number * scale:.4g}"


def write_report(spec: SweepSpec, rows: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """Write ``out/report.md`` and its figures (``out/figures/``) from the sweep's rows.

    Args:
        spec: The sweep file.
        rows: The rows of its experiments.
        out: The sweep's output folder.

    Returns:
        The files written.
    """
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    keys = list(spec.keys)
    counts = {s: sum(r.get("status") == s for r in rows) for s in ("ok", "diverged", "error")}
    lines = [
        f"# Sweep {spec.source.name}",
        "",
        f"Base config `{spec.base}`; {len(rows)} runs: {counts['ok']} ok, {counts['diverged']} diverged, "
        f"{counts['error']} failed. Swept: {', '.join(f'`{k}`' for k in keys) or 'nothing'}"
        f"{'; controllers ' + ', '.join(spec.controllers) if spec.controllers else ''}. "
        "Every row is in `results.parquet`.",
        "",
    ]
    files: list[Path] = []
    drawn = [key for key in spec.grid if _plot_over_key(rows, key, figures / f"over_{key}.png")]
    if drawn:
        lines += ["## The metrics over each swept key", ""]
        lines += [f"![{key}](figures/over_{key}.png)" for key in drawn] + [""]
        files += [figures / f"over_{key}.png" for key in drawn]
    front = _plot_pareto(rows, figures / "pareto.png")
    files.append(figures / "pareto.png")
    lines += [
        "## Peak hold error against peak torque",
        "",
        "![pareto](figures/pareto.png)",
        "",
        "The Pareto front (no run has both a lower peak torque and a lower peak hold error):",
        "",
        "| peak torque [N m] | peak hold error [mm] | funnel violations | setting | id |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {_fmt(r.get('max_torque'))} | {_fmt(r.get('peak_hold_error'), 1e3)} | {_fmt(r.get('funnel_violations'))} "
        f"| {_settings(r, keys)} | `{r['id']}` |"
        for r in front
    ]
    best = best_settings(rows)
    lines += ["", "## Best setting per metric (runs with 0 funnel violations that did not diverge)", ""]
    if best:
        lines += ["| metric | best | setting | id |", "|---|---|---|---|"]
        for column, label, scale, _ in BEST_METRICS:
            if column in best:
                r = best[column]
                lines.append(f"| {label} | {_fmt(r.get(column), scale)} | {_settings(r, keys)} | `{r['id']}` |")
    else:
        lines.append("No run kept its error inside the funnel.")
    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        lines += ["", "## Runs that diverged or failed", "", "| status | setting | message | id |", "|---|---|---|---|"]
        lines += [
            f"| {r.get('status')} | {_settings(r, keys)} | {str(r.get('message') or '').replace('|', '/')} | "
            f"`{r['id']}` |"
            for r in bad
        ]
    atomic_write_bytes(out / "report.md", ("\n".join(lines) + "\n").encode())
    return [out / "report.md", *files]
