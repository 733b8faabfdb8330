"""Headless Chromium screenshots: the browser is found on PATH, and its absence says how to install it."""

from __future__ import annotations

from pathlib import Path

import pytest

from nsppc.viz import screenshot as screenshot_module
from nsppc.viz.errors import ReplayError
from nsppc.viz.screenshot import CHROMIUM_FLAGS, CHROMIUM_NAMES, find_chromium, screenshot


def test_find_chromium_takes_the_first_name_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    found = {"google-chrome": "/opt/google-chrome", "chromium-browser": "/usr/bin/chromium-browser"}
    monkeypatch.setattr(screenshot_module.shutil, "which", found.get)
    assert find_chromium() == "/usr/bin/chromium-browser"  # earlier in CHROMIUM_NAMES than google-chrome
    monkeypatch.setattr(screenshot_module.shutil, "which", lambda name: None)
    assert find_chromium() is None
    assert CHROMIUM_NAMES[0] == "chromium" and "--headless" in CHROMIUM_FLAGS


def test_a_missing_page_or_browser_is_an_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ReplayError, match="no such page"):
        screenshot(tmp_path / "missing.html", tmp_path / "x.png", chromium="/bin/true")
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    with pytest.raises(ReplayError, match="failed to render"):  # /bin/true writes no image
        screenshot(page, tmp_path / "x.png", chromium="/bin/true")
    assert not (tmp_path / "x.png").exists()
    monkeypatch.setattr(screenshot_module.shutil, "which", lambda name: None)
    with pytest.raises(ReplayError, match=r"scripts/install_chromium\.sh"):
        screenshot(page, tmp_path / "x.png")
