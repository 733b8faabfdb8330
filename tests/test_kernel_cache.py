"""The kernel cache follows the sources that hold compiled code (Numba alone sees only a function's own file)."""

from __future__ import annotations

from pathlib import Path

from nsppc.control import kernel_cache


def test_the_cache_is_emptied_when_a_kernel_source_changes_and_kept_otherwise(tmp_path: Path) -> None:
    package, folder = tmp_path / "package", tmp_path / "cache"
    (package / "sub").mkdir(parents=True)
    folder.mkdir()
    (package / "a.py").write_text("@kernel\ndef f(): return 1\n")
    (package / "sub" / "b.py").write_text("@inline_kernel\ndef g(): return 2\n")
    (package / "cli.py").write_text("x = 1  # no compiled code\n")
    cached = [folder / "a.f-10.py311.nbi", folder / "a.f-10.py311.1.nbc"]
    for path in cached:
        path.write_bytes(b"old")
    assert kernel_cache.refresh(folder, package)  # no stamp yet: filled from unknown sources
    assert not any(path.exists() for path in cached)
    for path in cached:
        path.write_bytes(b"new")
    assert not kernel_cache.refresh(folder, package)  # same sources: kept
    (package / "cli.py").write_text("x = 1  # an edited comment, still no compiled code\n")
    assert not kernel_cache.refresh(folder, package)  # a file without kernels: kept
    assert all(path.exists() for path in cached)
    (package / "sub" / "b.py").write_text("@inline_kernel\ndef g(): return 3\n")  # another file's kernel
    assert kernel_cache.refresh(folder, package)
    assert not any(path.exists() for path in cached)
    assert (folder / kernel_cache.STAMP_NAME).read_text() == kernel_cache.sources_hash(package)


def test_the_package_cache_is_stamped_with_its_sources() -> None:
    folder = kernel_cache.cache_folder()
    assert folder is not None
    assert (folder / kernel_cache.STAMP_NAME).read_text() == kernel_cache.sources_hash()


def test_only_files_with_compiled_code_key_the_cache() -> None:
    names = {path.relative_to(kernel_cache.PACKAGE).as_posix() for path in kernel_cache.kernel_sources()}
    assert "control/linalg.py" in names
    assert not {"cli.py", "viz/plots.py", "config.py"} & names
