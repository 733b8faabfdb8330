"""Where the shipped configs and URDFs are: the checkout's folders, or the copies installed with the package.

In a checkout (and an editable install) the commands use the repository's top-level ``configs/`` and ``urdf/``,
which the README, the tests and users refer to. A wheel (``pip install .``) carries copies of both as package
data, in ``nsppc/_assets/configs`` and ``nsppc/_assets/urdf`` (``pyproject.toml`` maps them), side by side as in
the checkout, so that a config's relative ``robot.urdf: ../urdf/...`` resolves in either layout.
"""

from __future__ import annotations

from pathlib import Path

from nsppc.errors import ConfigError

__all__ = ["asset_dir", "configs_dir", "shipped", "shipped_names", "urdf_dir"]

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


def shipped_names(sweeps: bool = False) -> list[str]:
    """The names of the shipped configs (``configs/*.yaml``), or of the shipped sweeps (``configs/sweeps/``)."""
    folder = configs_dir() / "sweeps" if sweeps else configs_dir()
    return sorted(path.stem for path in folder.glob("*.yaml"))


def shipped(path: str | Path, sweeps: bool = False) -> Path:
    """A config (or sweep) file as the user named it: the file itself when it exists, else a shipped one.

    A wheel install has the shipped files inside the package, where ``configs/paper_planar_step.yaml`` relative to
    the working folder is not. So a name that is not a file is looked up among the shipped files by its name
    (``paper_planar_step``, ``paper_planar_step.yaml``) or its path in the repository
    (``configs/paper_planar_step.yaml``, ``configs/sweeps/paper_gains.yaml``, ``sweeps/paper_gains.yaml``). Nothing
    outside the shipped folder is looked at.

    Returns:
        ``path`` when it is a file or nothing shipped has that name (the caller reports it missing), else the
        shipped file.
    """
    given = Path(path)
    if given.exists():
        return given
    parts = list(given.parts)
    if parts and parts[0] == "configs":
        parts = parts[1:]
    if sweeps and parts and parts[0] == "sweeps":
        parts = parts[1:]
    if len(parts) != 1 or parts[0] in ("", ".", ".."):
        return given
    name = parts[0].removesuffix(".yaml")
    candidate = (configs_dir() / "sweeps" if sweeps else configs_dir()) / f"{name}.yaml"
    return candidate if name in shipped_names(sweeps) else given
