"""The cache folder across runs (rnpid_verify.user_cache): bounded in size, oldest use first,
and nothing but its own entries is ever removed."""

from __future__ import annotations

import os

from rnpid_verify import user_cache
from rnpid_verify.user_cache import CachedText, entries, trim


def _entry(path, size: int, mtime: float):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"x" * size)
    os.utime(path, (mtime, mtime))
    return path


def _key(k: int) -> str:
    return f"{k:040x}"


def test_trim_removes_the_entries_used_longest_ago_down_to_the_cap(tmp_path):
    libs = [_entry(tmp_path / f"rodas4_step-{_key(k)}.so", 1000, 100.0 + k) for k in range(4)]
    texts = [_entry(tmp_path / "formulas" / f"arb-{_key(10 + k)}.txt", 500, 110.0 + k)
             for k in range(2)]
    removed = trim(tmp_path, 3100)      # 5000 bytes in all
    assert removed == libs[:2]          # the oldest two bring it to 3000
    assert all(p.exists() for p in libs[2:] + texts)
    assert trim(tmp_path, 3100) == []


def test_other_files_in_the_folder_are_never_removed(tmp_path):
    """$RNPID_CACHE_DIR may name a folder shared with other files: only this package's
    entries (a name, 40 hex digits, .so or .txt, at the top or in a kind's folder) go."""
    mine = _entry(tmp_path / f"arb-{_key(1)}.so", 10, 1.0)
    others = [_entry(tmp_path / "notes.txt", 10_000, 0.0),
              _entry(tmp_path / f"photo-{_key(2)}.jpg", 10_000, 0.0),
              _entry(tmp_path / "project" / f"arb-{_key(3)}.txt", 10_000, 0.0),
              _entry(tmp_path / "formulas" / "readme.txt", 10_000, 0.0)]
    assert set(entries(tmp_path)) == {mine}
    assert trim(tmp_path, 0) == [mine]
    assert all(p.exists() for p in others)


def test_a_use_touches_the_entry_and_the_first_save_bounds_the_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("RNPID_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("RNPID_CACHE_MAX_MB", "0.002")        # 2000 bytes
    user_cache._trimmed_once.cache_clear()
    old = [_entry(tmp_path / "formulas" / f"numpy-{_key(k)}.txt", 1200, 10.0 + k)
           for k in range(3)]
    used = CachedText(old[0])
    used.save("kept")                   # written now, so it is the newest use
    assert used.load() == "kept"
    assert not old[1].exists()          # the oldest others go first, down to the cap
    assert old[0].exists() and old[2].exists()
    assert sum(p.stat().st_size for p in entries(tmp_path)) <= 2000
    # trimmed once per process: a later save adds without scanning again
    CachedText.of("formulas", "numpy", b"more").save("y" * 3000)
    assert old[2].exists()
    user_cache._trimmed_once.cache_clear()


def test_cached_value_computes_once_and_survives_a_damaged_entry(tmp_path, monkeypatch):
    from rnpid_verify.user_cache import _check_line, cached_value

    monkeypatch.setenv("RNPID_CACHE_DIR", str(tmp_path))
    user_cache._trimmed_once.cache_clear()
    calls = []

    def compute():
        calls.append(1)
        return {"M": [1, 2], "g": (3,)}

    first = cached_value("dynamics", "planar", user_cache.__file__, ("key", 1), compute)
    again = cached_value("dynamics", "planar", user_cache.__file__, ("key", 1), compute)
    assert first == again == {"M": [1, 2], "g": (3,)} and calls == [1]
    other = cached_value("dynamics", "planar", user_cache.__file__, ("key", 2), compute)
    assert other == first and calls == [1, 1]          # another key, computed
    # a text that passes its checksum but is no pickle: computed again, rewritten
    for entry in (tmp_path / "dynamics").iterdir():
        entry.write_text(_check_line("not base64!") + "\nnot base64!", encoding="utf-8")
    assert cached_value("dynamics", "planar", user_cache.__file__, ("key", 1),
                        compute) == first
    assert calls == [1, 1, 1]
    assert cached_value("dynamics", "planar", user_cache.__file__, ("key", 1),
                        compute) == first and calls == [1, 1, 1]
    user_cache._trimmed_once.cache_clear()


def test_a_later_derivation_reads_the_simplified_dynamics_from_disk(tmp_path, monkeypatch,
                                                                     certified_config):
    """M(q), g(q) and C(q, q̇) of a planar arm are simplified once; a later derivation
    reads the same expressions and does no simplification (C is named by M's structure,
    so the M read back names the same C as the M computed)."""
    from rnpid_verify.derivations import mechanics
    from rnpid_verify.derivations.model import build_model

    monkeypatch.setenv("RNPID_CACHE_DIR", str(tmp_path))
    user_cache._trimmed_once.cache_clear()
    runs = []
    real_m, real_c = mechanics._planar_dynamics, mechanics._christoffel
    monkeypatch.setattr(mechanics, "_planar_dynamics",
                        lambda *a: runs.append("M") or real_m(*a))
    monkeypatch.setattr(mechanics, "_christoffel", lambda *a: runs.append("C") or real_c(*a))
    first = build_model(certified_config)
    second = build_model(certified_config)
    assert runs == ["M", "C"]
    assert first.M == second.M and first.g == second.g and first.C == second.C
    names = sorted(p.name.split("-")[0] for p in (tmp_path / "dynamics").iterdir())
    assert names == ["christoffel", "planar"]
    user_cache._trimmed_once.cache_clear()


def test_a_later_certificate_reads_the_quantities_and_their_derivatives_from_disk(
        tmp_path, monkeypatch, certified_config):
    """The bound quantities (simplified determinants, Ĵ⁻¹) and the exact derivatives of
    what the certificate bounds are derived once; a later process reads equal expressions
    (the in-process memo and lru cache are bypassed here as a new process would)."""
    from rnpid_verify.derivations import calculus, quantities
    from rnpid_verify.derivations.model import build_model

    monkeypatch.setenv("RNPID_CACHE_DIR", str(tmp_path))
    user_cache._trimmed_once.cache_clear()
    runs = []
    real_q, real_d = quantities._derived_quantities, calculus._derived
    monkeypatch.setattr(quantities, "_derived_quantities",
                        lambda m: runs.append("Q") or real_q(m))
    monkeypatch.setattr(calculus, "_derived", lambda *a: runs.append("D") or real_d(*a))
    found = []
    for _ in range(2):
        calculus._cached.cache_clear()
        Q = quantities.bound_quantities(build_model(certified_config))
        rows = calculus.gradients_and_hessians(list(Q.Jhat_invT_M), list(Q.q))
        found.append((Q, rows))
    assert runs == ["Q", "D"]
    (Q1, d1), (Q2, d2) = found
    assert Q1.Jhat_inv == Q2.Jhat_inv and Q1.det_J == Q2.det_J and Q1.upsilon == Q2.upsilon
    assert d1 == d2 and any(e != 0 for row in d1[1] for e in row)
    assert sorted(p.name.split("-")[0] for p in (tmp_path / "symbolic").iterdir()) == [
        "derivatives", "quantities"]
    calculus._cached.cache_clear()
    user_cache._trimmed_once.cache_clear()
