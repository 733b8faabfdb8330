"""Where the shipped configs and URDFs are: the checkout's folders, or the copies installed with the package.

In a checkout (and an editable install) the commands use the repository's top-level ``configs/`` and ``urdf/``,
which the README, the tests and users refer to. A wheel (``pip install .``) carries copies of both as package
data, in ``nsppc/_assets/configs`` and ``nsppc/_assets/urdf`` (``pyproject.toml`` maps them), side by side as in
the checkout, so that a config's relative ``robot.urdf: ../urdf/...`` resolves in either layout.
"""

from __future__ import annotations

from pathlib import Path

from nsppc.errors import ConfigError

__all__ = ["asset_dir", "configs_dir", "urdf_dir"]

_PACKAGE = Path(__file__).resolve().parent
_INSTALLED = _PACKAGE / "_assets"


def _checkout() -> Path | None:
    """The repository holding this package's source (``<repo>/src/nsppc``), or ``None`` when installed."""
    if _PACKAGE.parent.name != "src":
        return None
    return _PACKAGE.parent.parent


def asset_dir(name: str) -> Path:
    """One of the shipped asset folders.

    Args:
        name: ``"configs"`` or ``"urdf"``.

    Returns:
        The checkout's folder ``<repo>/<name>`` when it exists next to ``src/``, else the copy installed inside the
        package (``nsppc/_assets/<name>``).

    Raises:
        ConfigError: Neither folder exists (an install without its package data).
    """
    root = _checkout()
    candidates = ([root / name] if root is not None else []) + [_INSTALLED / name]
    for folder in candidates:
        if folder.is_dir():
            return folder
    tried = ", ".join(str(folder) for folder in candidates)
    raise ConfigError(f"the shipped {name}/ folder was not found (looked in {tried}): reinstall nsppc")


def configs_dir() -> Path:
    """The shipped experiment configs (``configs/``, with ``sweeps/``)."""
    return asset_dir("configs")


def urdf_dir() -> Path:
    """The shipped URDFs (``urdf/``, with ``planar3/planar3.urdf``)."""
    return asset_dir("urdf")
