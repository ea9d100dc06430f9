"""Exact cancellation checks of the proof's algebra (38)-(39) for generic matrices."""

from __future__ import annotations

import pytest

from rnpid_verify.audit.symbolic import derivative_identities


@pytest.mark.parametrize("n", [1, 2])
def test_derivative_identities(n):
    """For every arm with Ṁ = C + Cᵀ ((7)) and every Ĵ, s, Ψ:
    V̇ − (38) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇ − q̇ᵀ(J − Ĵ)ᵀK_IΨ,  V̇ − (39) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇,
    V̇ is free of Ψ, and both discrepancy terms are not identically zero."""
    ids = derivative_identities(n)
    assert ids.n == n
    assert ids.v38_gap and ids.v38_wdot_gap and ids.v39_gap and ids.psi_cancels
    assert ids.missing_nonzero and ids.u_discrepancy_nonzero
    assert ids.all_hold
