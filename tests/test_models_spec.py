"""The spec loader's guard against Numba machine code compiled for another hw/gng_spec.toml."""
from __future__ import annotations

from pathlib import Path

from discmahn_models.spec import SPEC_PATH, drop_stale_numba_cache


def _cached(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.suffix in (".nbi", ".nbc"))


def test_a_changed_spec_drops_the_cached_code_and_the_same_spec_keeps_it(tmp_path):
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    spec = SPEC_PATH.read_bytes()
    for name in ("kernel.sweep-63.py311.nbi", "kernel.sweep-63.py311.1.nbc"):
        (cache / name).write_bytes(b"compiled")
    (cache / "kernel.cpython-311.pyc").write_bytes(b"bytecode")

    assert drop_stale_numba_cache(cache, spec)            # no stamp yet: compiled against an unknown spec
    assert _cached(cache) == [] and (cache / "kernel.cpython-311.pyc").exists()

    (cache / "kernel.sweep-63.py311.nbi").write_bytes(b"recompiled")
    assert not drop_stale_numba_cache(cache, spec)        # the same spec: the new code stays
    assert _cached(cache) == ["kernel.sweep-63.py311.nbi"]

    edited = spec.replace(b"DEG_MAX = 8", b"DEG_MAX = 6")
    assert edited != spec
    assert drop_stale_numba_cache(cache, edited)          # one constant changed: dropped again
    assert _cached(cache) == []


def test_a_missing_cache_directory_is_made_and_stamped(tmp_path):
    cache = tmp_path / "__pycache__"
    assert not drop_stale_numba_cache(cache, b"[format]\n")
    assert (cache / "gng_spec.sha256").read_text()
