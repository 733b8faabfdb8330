"""The verdicts and tables of the observer comparison (``nsppc bench --observers``, :mod:`nsppc.bench.observers`).

A run is a dict of :class:`~nsppc.bench.observers.ObserverRun`'s fields (SI units). Per scenario:

* the **best** observer is the one with the lowest key ``(diverged, funnel violations, peak hold error)``: a run
  that keeps the funnel beats one that leaves it, then the tighter hold wins;
* an observer **holds worse than** ``none`` when it diverged where ``none`` did not, has more funnel violations,
  or a peak hold error more than :data:`WORSE_MARGIN` above ``none``'s.
"""

from __future__ import annotations

import csv
import io
from typing import Any

from nsppc.bench.cells import cell as _cell

__all__ = ["CSV_COLUMNS", "REFERENCE", "WORSE_MARGIN", "csv_text", "observers_markdown", "verdicts"]

#: The observer every other one is compared with.
REFERENCE = "none"
#: Relative margin on the peak hold error below which two runs count as holding equally well [-] (1 %).
WORSE_MARGIN = 0.01
#: The columns of ``observers.csv`` (units in the names: mm, N m, rad).
CSV_COLUMNS: tuple[str, ...] = (
    "scenario",
    "source",
    "observer",
    "diverged",
    "funnel_violations",
    "min_funnel_margin",
    "peak_hold_error_mm",
    "mean_final_hold_error_mm",
    "max_torque_Nm",
    "max_null_deflection_rad",
    "ratio_to_none",
    "worse_than_none",
    "best",
)


def _key(run: dict[str, Any]) -> tuple[bool, int, float]:
    peak = run["peak_hold_error"]
    return bool(run["diverged"]), int(run["funnel_violations"]), float("inf") if peak is None else float(peak)


def _worse(run: dict[str, Any], reference: dict[str, Any]) -> bool:
    if run["diverged"] and not reference["diverged"]:
        return True
    if run["funnel_violations"] > reference["funnel_violations"]:
        return True
    peak, base = run["peak_hold_error"], reference["peak_hold_error"]
    if peak is None or base is None:
        return peak is None and base is not None
    return bool(peak > base * (1.0 + WORSE_MARGIN))


def verdicts(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Judge the runs: each run's ratio to ``none`` and verdict, the best observer per scenario, totals.

    Args:
        rows: The runs (dicts of ``ObserverRun`` fields), several observers per scenario.

    Returns:
        ``runs`` (the rows with ``ratio_to_none``, ``worse_than_none`` (``None`` for ``none`` itself or a scenario
        without a ``none`` run) and ``best``), ``best`` (scenario -> observer) and ``totals`` (observer ->
        ``best_in``, ``worse_than_none_in``, ``funnel_violations``, ``max_ratio_to_none``).
    """
    scenarios = list(dict.fromkeys(row["scenario"] for row in rows))
    best: dict[str, str] = {}
    judged: list[dict[str, Any]] = []
    for scenario in scenarios:
        group = [row for row in rows if row["scenario"] == scenario]
        winner = min(group, key=_key)
        best[scenario] = winner["observer"]
        reference = next((row for row in group if row["observer"] == REFERENCE), None)
        for row in group:
            ratio = None
            worse = None
            if reference is not None and row is not reference:
                worse = _worse(row, reference)
            if reference is not None and row["peak_hold_error"] is not None and reference["peak_hold_error"]:
                ratio = row["peak_hold_error"] / reference["peak_hold_error"]
            judged.append({**row, "ratio_to_none": ratio, "worse_than_none": worse, "best": row is winner})
    totals: dict[str, dict[str, Any]] = {}
    for observer in dict.fromkeys(row["observer"] for row in rows):
        mine = [row for row in judged if row["observer"] == observer]
        ratios = [row["ratio_to_none"] for row in mine if row["ratio_to_none"] is not None]
        totals[observer] = {
            "best_in": sum(1 for row in mine if row["best"]),
            "worse_than_none_in": sorted(row["scenario"] for row in mine if row["worse_than_none"]),
            "funnel_violations": sum(int(row["funnel_violations"]) for row in mine),
            "max_ratio_to_none": max(ratios, default=None),
        }
    return {"runs": judged, "best": best, "totals": totals}


def _csv_row(run: dict[str, Any]) -> list[Any]:
    def scaled(value: float | None, scale: float) -> Any:
        return "" if value is None else value * scale

    return [
        run["scenario"],
        run["source"],
        run["observer"],
        run["diverged"],
        run["funnel_violations"],
        scaled(run["min_funnel_margin"], 1.0),
        scaled(run["peak_hold_error"], 1e3),
        scaled(run["mean_final_hold_error"], 1e3),
        run["max_torque"],
        scaled(run["max_null_deflection"], 1.0),
        scaled(run["ratio_to_none"], 1.0),
        "" if run["worse_than_none"] is None else run["worse_than_none"],
        run["best"],
    ]


def csv_text(runs: list[dict[str, Any]]) -> str:
    """``observers.csv``: one line per judged run, the columns of :data:`CSV_COLUMNS`."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for run in runs:
        writer.writerow(_csv_row(run))
    return buffer.getvalue()


def observers_markdown(summary: dict[str, Any]) -> str:
    """``observers.md`` (and ``benchmarks/OBSERVERS.md``): the command, the per-scenario matrix, totals, every run.

    Args:
        summary: What ``observers.json`` holds: ``command``, ``observers``, ``scenarios``, ``runs`` (judged),
            ``best`` and ``totals``.
    """
    observers: list[str] = summary["observers"]
    runs: list[dict[str, Any]] = summary["runs"]
    lines = [
        "# Observer comparison: PPC with each disturbance observer",
        "",
        f"Generated by `{summary['command']}` (`src/nsppc/bench/observers.py`). Every scenario is a config whose "
        "controller is PPC (`configs/`, and the extra arms of `benchmarks/arms/`), run with each observer and "
        "everything else of its config kept (gains, funnel, disturbances). Metrics as in `docs/metrics.md`, from "
        "the logged state. Best: fewest funnel violations, then lowest peak hold error. Worse than `none`: "
        f"diverged or more funnel violations than `none`, or a peak hold error more than {WORSE_MARGIN:.0%} above "
        "`none`'s.",
        "",
        "## Peak hold error [mm] per scenario",
        "",
        "| scenario | " + " | ".join(observers) + " | best | worse than none |",
        "|---|" + "---|" * len(observers) + "---|---|",
    ]
    for scenario in summary["scenarios"]:
        name = scenario["name"]
        group = {run["observer"]: run for run in runs if run["scenario"] == name}
        cells = []
        for observer in observers:
            run = group.get(observer)
            text = "–" if run is None else _cell(run["peak_hold_error"], 1e3)
            if run is not None and run["funnel_violations"]:
                text += f" ({run['funnel_violations']} viol.)"
            cells.append(f"**{text}**" if run is not None and run["best"] else text)
        worse = [observer for observer, run in group.items() if run["worse_than_none"]]
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {summary['best'].get(name, '–')} | {', '.join(worse) or '–'} |"
        )
    lines += [
        "",
        "## Per observer",
        "",
        f"| observer | best in (of {len(summary['scenarios'])}) | worse than none in | funnel violations (all runs) "
        "| largest ratio to none |",
        "|---|---|---|---|---|",
    ]
    for observer in observers:
        total = summary["totals"].get(observer)
        if total is None:
            continue
        worse_in = ", ".join(total["worse_than_none_in"]) or ("–" if observer == REFERENCE else "none")
        lines.append(
            f"| {observer} | {total['best_in']} | {worse_in} | {total['funnel_violations']} | "
            f"{_cell(total['max_ratio_to_none'], digits=2)} |"
        )
    lines += [
        "",
        "## Every run",
        "",
        "| scenario | observer | diverged | funnel violations | min margin | peak hold error [mm] | mean final hold "
        "error [mm] | max torque [N m] | max null deflection [rad] | ratio to none | worse than none |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        lines.append(
            f"| {run['scenario']} | {run['observer']} | {_cell(run['diverged'])} | {_cell(run['funnel_violations'])} | "
            f"{_cell(run['min_funnel_margin'])} | {_cell(run['peak_hold_error'], 1e3)} | "
            f"{_cell(run['mean_final_hold_error'], 1e3)} | {_cell(run['max_torque'], digits=1)} | "
            f"{_cell(run['max_null_deflection'], digits=3)} | {_cell(run['ratio_to_none'], digits=2)} | "
            f"{_cell(run['worse_than_none'])} |"
        )
    lines += [
        "",
        "Max torque is in N m (N at a prismatic joint); null deflection mixes rad and m on the arm with a slider.",
    ]
    return "\n".join(lines) + "\n"
