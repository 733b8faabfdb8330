"""The README's snippets run as printed, and every ``nsppc.<name>`` it mentions exists after ``import nsppc``."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")
SNIPPETS = re.findall(r"^```python\n(.*?)^```", README, flags=re.DOTALL | re.MULTILINE)
NAMES = sorted(set(re.findall(r"`(nsppc(?:\.\w+)+)", README)))


def test_the_readme_has_snippets_and_names() -> None:
    assert SNIPPETS and "nsppc.SimLog.load" in NAMES and "nsppc.sim.simulator.Simulator" in NAMES


@pytest.mark.parametrize("snippet", SNIPPETS, ids=[f"snippet{i}" for i in range(len(SNIPPETS))])
def test_every_python_snippet_runs_as_printed(snippet: str) -> None:
    result = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr


def test_every_name_the_readme_mentions_exists_after_import_nsppc() -> None:
    parts = [name.split(".")[1:] for name in NAMES]
    lookups = "".join(f"\nthing = nsppc\nfor part in {p!r}: thing = getattr(thing, part)" for p in parts)
    code = "import nsppc" + lookups
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_every_path_the_readme_points_at_is_in_the_repository() -> None:
    links = re.findall(r"\]\(([^)#]+)\)", README)
    quoted = re.findall(r"`((?:\.\./|docs/|benchmarks/|configs/|scripts/|urdf/|src/)[\w./-]+)`", README)
    paths = [p for p in links if not p.startswith(("http://", "https://"))] + quoted
    assert "docs/derivation.md" in paths
    missing = [p for p in paths if not any(c in p for c in "<*") and "__pycache__" not in p and not (ROOT / p).exists()]
    outside = [p for p in paths if not (ROOT / p).resolve().is_relative_to(ROOT)]
    assert missing == [] and outside == [], (missing, outside)


def test_docs_metrics_defines_every_entry_of_metrics_json() -> None:
    import dataclasses

    from nsppc.metrics import HoldMetrics, RunMetrics

    text = (ROOT / "docs/metrics.md").read_text(encoding="utf-8")
    keys = [f.name for f in dataclasses.fields(RunMetrics)] + [f.name for f in dataclasses.fields(HoldMetrics)]
    keys += ["experiment", "contact", "warnings", "timings_s"]  # written beside them by run_experiment
    assert [key for key in keys if f"`{key}`" not in text] == []
    assert "docs/metrics.md" in README and "1 mm" in text
