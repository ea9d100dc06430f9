"""The result of a feasibility map (a 2-D grid, or a 1-D slice when ``y_param`` is None).

A map of 2000 × 2000 points keeps one byte per point for each status and for the binding
row (:class:`StatusCode`, an index into the row ids); the names are built only when a
reader asks for them (``result.statuses[row]``, ``result.binding``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import InitVar, dataclass, field
from enum import IntEnum

import numpy as np

from ..certificate import Status

__all__ = ["MapResult", "MAP_PARAMETERS", "StatusCode", "StatusRows", "encode_statuses",
           "decode_statuses"]

# Parameters a map may sweep. A gain K is swept as K = k·K̂ with K̂ the configured matrix
# divided by its largest eigenvalue (so a configured scalar gain k0·I sweeps k·I).
MAP_PARAMETERS = ("p", "K_p", "K_v", "K_I", "alpha", "eps_I", "rho", "eps", "m")


class StatusCode(IntEnum):
    """A status as one signed byte, ordered from worst to best, so that the worst status of
    several points is their minimum; zero, what a fresh array holds, is the undecided one
    (a forgotten point can never read as a proof or a refutation)."""

    FAILS = -1
    INCONCLUSIVE = 0
    HOLDS = 1


# The names by code + 1 (FAILS, INCONCLUSIVE, HOLDS).
_STATUS_NAMES = np.array([Status(c.name).value for c in sorted(StatusCode)], dtype="<U12")


def encode_statuses(values) -> np.ndarray:
    """int8 :class:`StatusCode` of an array of status names ("HOLDS", "FAILS",
    "INCONCLUSIVE"), or of codes (returned as int8); raises ``ValueError`` on anything else."""
    arr = np.asarray(values)
    if arr.dtype.kind in "iu":
        if arr.size and (arr.min() < StatusCode.FAILS or arr.max() > StatusCode.HOLDS):
            raise ValueError("status codes must be -1 (FAILS), 0 (INCONCLUSIVE) or 1 (HOLDS)")
        return arr.astype(np.int8, copy=False)
    out = np.full(arr.shape, StatusCode.INCONCLUSIVE, dtype=np.int8)
    names = arr.astype(str)
    known = np.zeros(arr.shape, bool)
    for code in StatusCode:
        at = names == code.name
        out[at] = code
        known |= at
    if not known.all():
        bad = sorted(set(np.unique(names[~known]).tolist()))
        raise ValueError(f"unknown status {bad[:3]}; expected HOLDS, FAILS or INCONCLUSIVE")
    return out


def decode_statuses(codes: np.ndarray) -> np.ndarray:
    """The status names ('<U12') of an array of :class:`StatusCode`."""
    return _STATUS_NAMES[np.asarray(codes, dtype=np.intp) + 1]


class StatusRows(Mapping):
    """Row id -> status names, decoded on access from the int8 codes in ``codes`` (read the
    codes there when a map is large: the names take 48 bytes a point)."""

    def __init__(self, codes: dict[str, np.ndarray]):
        self.codes = codes

    def __getitem__(self, row: str) -> np.ndarray:
        return decode_statuses(self.codes[row])

    def __contains__(self, row: object) -> bool:  # without decoding the row
        return row in self.codes

    def __iter__(self) -> Iterator[str]:
        return iter(self.codes)

    def __len__(self) -> int:
        return len(self.codes)

    def __repr__(self) -> str:
        return f"StatusRows({list(self.codes)})"


@dataclass(frozen=True, eq=False)
class MapResult:
    """Conditions of Theorem 1 and Section 2.3 over a grid of two (or one) parameters.

    Arrays have shape ``(len(y), len(x))`` (``(len(x),)`` for a slice). ``statuses`` maps a
    row id (a condition's stable id "28", "33", "34_damping", ..., or "22" and
    "assumption_1") to an array of "HOLDS"/"FAILS"/"INCONCLUSIVE" (built on access; the
    stored form is ``status_codes``, int8 :class:`StatusCode`); ``margins`` to float
    margins (NaN where none); ``labels`` to the equation label shown to readers;
    ``binding`` holds the id of the row that decides each point (the failing or the
    smallest-margin one; stored as ``binding_codes``, int8 indices into ``rows``);
    ``certified`` is True only where every condition HOLDS with rigorous constants;
    ``p_max`` is the largest certifiable p per point (NaN where none exists), when p is a
    free quantity of the map.

    ``statuses`` may be given as names or as codes, ``binding`` as row ids or as indices
    into the rows (the keys of ``statuses``, in order).
    """

    name: str
    x_param: str
    x: np.ndarray
    y_param: str | None
    y: np.ndarray | None
    statuses: InitVar[Mapping[str, np.ndarray]]
    margins: dict[str, np.ndarray]
    binding: InitVar[np.ndarray]
    certified: np.ndarray
    p_max: np.ndarray | None = None
    design_point: tuple[float, float | None] = (float("nan"), None)
    config_p: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    notes: str = ""
    labels: dict[str, str] = field(default_factory=dict)
    status_codes: dict[str, np.ndarray] = field(init=False)
    binding_codes: np.ndarray = field(init=False)

    def __post_init__(self, statuses, binding) -> None:
        if isinstance(statuses, StatusRows):
            codes = dict(statuses.codes)
        else:
            codes = {row: encode_statuses(st) for row, st in statuses.items()}
        object.__setattr__(self, "status_codes", codes)
        object.__setattr__(self, "binding_codes", _binding_codes(binding, list(codes)))

    @property
    def rows(self) -> tuple[str, ...]:
        """The row ids, in the order of ``statuses`` (``binding_codes`` index them)."""
        return tuple(self.status_codes)


def _binding_codes(binding, rows: list[str]) -> np.ndarray:
    arr = np.asarray(binding)
    if arr.dtype.kind in "iu":
        if arr.size and (arr.min() < 0 or arr.max() >= len(rows)):
            raise ValueError("binding codes must index the rows of the map")
        return arr.astype(np.int8, copy=False)
    names = arr.astype(str)
    out = np.zeros(arr.shape, dtype=np.int8)
    known = np.zeros(arr.shape, bool)
    for k, row in enumerate(rows):
        at = names == row
        out[at] = k
        known |= at
    if not known.all():
        raise ValueError(f"binding names rows that the map does not have: "
                         f"{sorted(set(np.unique(names[~known]).tolist()))[:3]}")
    return out


# Set after the class: in its body a property would become the default of the InitVar of
# the same name.
MapResult.statuses = property(
    lambda self: StatusRows(self.status_codes),
    doc="Row id -> status names (decoded on access from ``status_codes``).")
MapResult.binding = property(
    lambda self: np.array(self.rows)[self.binding_codes],
    doc="The id of the binding row per point (decoded on access from ``binding_codes``).")
