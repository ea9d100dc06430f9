"""Exact cancellation checks of the proof's algebra (38)-(39) for generic matrices."""

from __future__ import annotations

import dataclasses
import json

import pytest

from rnpid_verify import user_cache
from rnpid_verify.audit import symbolic
from rnpid_verify.audit.symbolic import derivative_identities


@pytest.mark.parametrize("n", [1, 2])
def test_derivative_identities(n):
    """For every arm with Ṁ = C + Cᵀ ((7)) and every Ĵ, s, Ψ:
    V̇ − (38) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇ − q̇ᵀ(J − Ĵ)ᵀK_IΨ,  V̇ − (39) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇,
    V̇ is free of Ψ, and both discrepancy terms are not identically zero (proved here, not
    read from the cache on disk)."""
    ids = symbolic._prove(n)
    assert ids.n == n
    assert ids.v38_gap and ids.v38_wdot_gap and ids.v39_gap and ids.psi_cancels
    assert ids.missing_nonzero and ids.u_discrepancy_nonzero
    assert ids.all_hold


def test_the_identities_are_proved_once_and_then_read_from_disk(tmp_path, monkeypatch):
    """A later process finds the answer on disk (no SymPy work); an entry whose text is
    not an answer for this n is proved again and rewritten."""
    monkeypatch.setenv("RNPID_CACHE_DIR", str(tmp_path))
    user_cache._trimmed_once.cache_clear()
    proofs = []
    real = symbolic._prove
    monkeypatch.setattr(symbolic, "_prove", lambda n: proofs.append(n) or real(n))
    first = derivative_identities.__wrapped__(1)
    again = derivative_identities.__wrapped__(1)
    assert proofs == [1] and again == first and again.all_hold
    (entry,) = (tmp_path / "identities").iterdir()
    wrong = json.dumps(dataclasses.asdict(first) | {"n": 7})
    entry.write_text(user_cache._check_line(wrong) + "\n" + wrong, encoding="utf-8")
    assert derivative_identities.__wrapped__(1) == first
    assert proofs == [1, 1]
    assert derivative_identities.__wrapped__(1) == first and proofs == [1, 1]
    user_cache._trimmed_once.cache_clear()
