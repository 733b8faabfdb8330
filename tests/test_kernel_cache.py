"""The kernel cache follows the package's sources (Numba alone sees only a function's own file)."""

from __future__ import annotations

from pathlib import Path

from nsppc import kernel_cache


def test_the_cache_is_emptied_when_any_source_changes(tmp_path: Path) -> None:
    package, folder = tmp_path / "package", tmp_path / "cache"
    package.mkdir()
    folder.mkdir()
    (package / "a.py").write_text("x = 1\n")
    (package / "b.py").write_text("y = 2\n")
    cached = [folder / "a.f-10.py311.nbi", folder / "a.f-10.py311.1.nbc"]
    for path in cached:
        path.write_bytes(b"old")
    assert kernel_cache.refresh(folder, package)  # no stamp yet: filled from unknown sources
    assert not any(path.exists() for path in cached)
    for path in cached:
        path.write_bytes(b"new")
    assert not kernel_cache.refresh(folder, package)  # same sources: kept
    assert all(path.exists() for path in cached)
    (package / "b.py").write_text("y = 3\n")  # another file than the cached function's
    assert kernel_cache.refresh(folder, package)
    assert not any(path.exists() for path in cached)
    assert (folder / kernel_cache.STAMP_NAME).read_text() == kernel_cache.sources_hash(package)


def test_the_package_cache_is_stamped_with_its_sources() -> None:
    folder = kernel_cache.cache_folder()
    assert folder is not None
    assert (folder / kernel_cache.STAMP_NAME).read_text() == kernel_cache.sources_hash()
