"""Screenshots of a page (a replay) with headless Chromium, for the README and the replay tests.

>>> screenshot("run.html", "run.png")                 # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

from nsppc.atomic import atomic_write_bytes
from nsppc.viz.errors import ReplayError

__all__ = ["CHROMIUM_FLAGS", "CHROMIUM_NAMES", "find_chromium", "screenshot"]

#: Chromium executables looked for, in order, when none is given.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Flags for a headless screenshot: software WebGL, no network services, no first-run or profile state.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--hide-scrollbars",
)


def find_chromium() -> str | None:
    """The path of a Chromium (or Chrome) executable on ``PATH``, or ``None``."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1200, 900),
    chromium: str | None = None,
    timeout: float = 60.0,
    virtual_time_budget: int | None = None,
) -> Path:
    """Render an HTML file (a replay) to a PNG with headless Chromium.

    Args:
        html_path: The page.
        png_path: The PNG to write (atomically); its folder must exist.
        size: Window width and height [px].
        chromium: The browser executable; default: the first of :data:`CHROMIUM_NAMES` on ``PATH``.
        timeout: Seconds before the browser (its whole process group) is killed and the call fails [s].
        virtual_time_budget: If given, Chromium's ``--virtual-time-budget`` [ms] (the page's clock runs this far
            before the capture); by default the capture follows the page load.

    Returns:
        The PNG's path.

    Raises:
        ReplayError: No Chromium was found (install it with ``scripts/install_chromium.sh``), it failed, timed
            out, or wrote no image.
    """
    browser = chromium or find_chromium()
    if browser is None:
        raise ReplayError(
            f"no Chromium found on PATH (looked for {', '.join(CHROMIUM_NAMES)}); "
            "install it with scripts/install_chromium.sh"
        )
    page = Path(html_path).resolve()
    if not page.is_file():
        raise ReplayError(f"no such page: {page}")
    target = Path(png_path)
    with tempfile.TemporaryDirectory(prefix="nsppc-chromium-") as scratch:
        shot = Path(scratch) / "shot.png"
        args = [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={Path(scratch) / 'profile'}",
            f"--screenshot={shot}",
            f"--window-size={int(size[0])},{int(size[1])}",
        ]
        if virtual_time_budget is not None:
            args.append(f"--virtual-time-budget={int(virtual_time_budget)}")
        args.append(page.as_uri())
        proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            raise ReplayError(f"{browser} did not render {page} within {timeout:g} s") from None
        finally:
            _kill_group(proc)  # the browser's helper processes, if any outlived it
        if proc.returncode != 0 or not shot.is_file():
            text = output.decode("utf-8", "replace").strip()[-2000:]
            raise ReplayError(f"{browser} failed to render {page} (exit code {proc.returncode}):\n{text}")
        data = shot.read_bytes()
    atomic_write_bytes(target, data)
    return target


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    """Kill the process group a browser was started in (its own session), then reap the browser."""
    killpg = getattr(os, "killpg", None)
    if killpg is None:  # pragma: no cover - not POSIX: no process groups, kill the browser only
        with contextlib.suppress(OSError):
            proc.kill()
    else:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10.0)
