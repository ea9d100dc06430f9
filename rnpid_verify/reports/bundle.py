"""Everything a report renders, gathered by the CLI (reports only render what they get)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..certificate import Certificate
from ..config import Config

__all__ = ["ReportBundle"]


@dataclass(frozen=True, eq=False)
class ReportBundle:
    """``config_text`` is the config file as given; ``verification`` is a
    :class:`rnpid_verify.verify.certify.Verification` (or None when it was not run);
    ``simulations`` a list of :class:`rnpid_verify.sim.result.SimResult`; ``claims`` the
    paper-claims table of the simulations; ``maps`` a list of
    :class:`rnpid_verify.design.map_result.MapResult`; ``synthesis`` and ``tuning`` the SDP
    gain synthesis and the ε_I interval of the paper's Section 2.3; ``audit`` the proof
    audit, when run; ``stability`` the closed-loop stage's
    :class:`~rnpid_verify.stability.result.ClosedLoopResult` (None when it did not run)."""

    config: Config
    config_text: str
    certificate: Certificate
    verification: Any = None
    model: Any = None
    simulations: list = field(default_factory=list)
    claims: list = field(default_factory=list)
    maps: list = field(default_factory=list)
    synthesis: Any = None
    tuning: Any = None
    audit: Any = None
    timings: dict[str, float] = field(default_factory=dict)
    stability: Any = None
