"""numba's kernel cache dropped when any kernel source changes (terramj.util.kernel_cache)."""

import pathlib

import pytest

from terramj.util import kernel_cache


def _tree(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "sub" / "kernel.py").write_text(
        "import numba\n\n@numba.njit\ndef f(x):\n    return x\n"
    )
    (root / "sub" / "caller.py").write_text("import numba\nfrom .kernel import f\n")
    (root / "plain.py").write_text("x = 1\n")
    return root


def _caches(root):
    for name in ("caller.g-3.py311.nbi", "caller.g-3.py311.1.nbc"):
        (root / "sub" / "__pycache__" / name).write_text("cached")
    return sorted(p.name for p in root.rglob("__pycache__/*.nb?"))


def test_an_edited_kernel_source_drops_every_cached_kernel(tmp_path):
    root = _tree(tmp_path)
    assert kernel_cache.drop_stale(root) == 0  # nothing cached yet: the stamp is written
    assert _caches(root) == ["caller.g-3.py311.1.nbc", "caller.g-3.py311.nbi"]
    # the sources unchanged: the cache stays
    assert kernel_cache.drop_stale(root) == 0
    assert len(list(root.rglob("__pycache__/*.nb?"))) == 2
    # a file without numba changes: the cache stays
    (root / "plain.py").write_text("x = 2\n")
    assert kernel_cache.drop_stale(root) == 0
    # the callee edited (the caller's own file is not): both cached files go
    (root / "sub" / "kernel.py").write_text(
        "import numba\n\n@numba.njit\ndef f(x):\n    return 2 * x\n"
    )
    assert kernel_cache.drop_stale(root) == 2
    assert list(root.rglob("__pycache__/*.nb?")) == []
    stamp = (root / "__pycache__" / kernel_cache.STAMP).read_text().strip()
    assert stamp == kernel_cache.sources_hash(root)


def test_the_package_stamp_is_its_kernel_sources_hash():
    import terramj

    root = pathlib.Path(terramj.__file__).resolve().parent
    stamp = root / "__pycache__" / kernel_cache.STAMP
    if not stamp.is_file():
        pytest.skip("a read-only install: neither numba nor the stamp can write beside it")
    assert stamp.read_text().strip() == kernel_cache.sources_hash(root)
