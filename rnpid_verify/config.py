"""The configuration schema: one validated, frozen description of an arm, its estimate,
the task, the workspace Ω, the controller and the run settings.

``load_config(path)`` is the only function that opens a file; ``parse_config_text(text,
name)`` reads TOML text and ``parse_config(mapping)`` is pure and is what tests call. An arm
given as a URDF file (``arm.model = "urdf"``) is read by the first two: they open the file
(relative to the configuration's folder), reduce it to planar link parameters
(:mod:`rnpid_verify.urdf`) and put them in the mapping as ``arm.chain``, ``kinematics`` and,
when the configuration has none, ``workspace``; ``parse_config`` then validates that mapping
without reading anything. Every
error is a :class:`~rnpid_verify.errors.ConfigError` whose message starts with the key path
(``controller.K_p: ...``) and says what is allowed and what was given. Units are SI: metres,
radians, seconds, newton-metres, kilograms.

Numbers are strict: a number field takes a TOML integer or float, never a boolean or a
string; a count takes an integer only. Each physical input is bounded by one of the
intervals below (README, "Input limits"): generous for any real arm, and small enough that
no bound or simulation overflows.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import re
import stat
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    PlainValidator,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from .errors import ConfigError

__all__ = [
    "Config", "load_config", "parse_config", "parse_config_text", "read_config_text",
    "config_sha256", "MAX_CONFIG_BYTES", "MAX_NESTING", "Interval",
    "read_urdf_bytes", "MAX_URDF_BYTES",
    "Kinematics", "Estimate", "Arm", "UrdfChain", "Task", "Workspace", "Shaping", "IntegralShaping",
    "Controller", "Verification", "Simulation", "LuGre", "Disturbance", "Noise", "Maps",
    "Report",
]

MAX_CONFIG_BYTES = 1_000_000  # a hand-written arm description is a few kB
# A URDF without meshes inlined: a humanoid's is a few hundred kB; no more is ever needed
# to describe three links, and lxml reads 5 MB in a fraction of a second.
MAX_URDF_BYTES = 5_000_000
MAX_JOINTS = 6
# Tables and lists inside one another: a valid config needs 4 (workspace.constraints.0.a)
MAX_NESTING = 8


# Input limits --------------------------------------------------------------------------

@dataclass(frozen=True)
class Interval:
    """The allowed values of a number, [lo, hi] or (lo, hi] (``open_below``), with its unit
    for messages."""

    lo: float
    hi: float
    unit: str = ""
    open_below: bool = False

    def __contains__(self, x: float) -> bool:
        above = self.lo < x if self.open_below else self.lo <= x
        return above and x <= self.hi

    def __str__(self) -> str:
        text = f"{'(' if self.open_below else '['}{_fmt(self.lo)}, {_fmt(self.hi)}]"
        return f"{text} {self.unit}" if self.unit else text


def _fmt(x: float) -> str:
    """1e7 rather than 1e+07 or 10000000."""
    if x != 0 and (abs(x) >= 1e4 or abs(x) < 1e-3):
        mantissa, exponent = f"{x:.6e}".split("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"
    return f"{x:.6g}"


# Geometry: 100 m links are six times Canadarm2's 17 m; Ω and q(0) within ±100 rad
# (16 turns) cover any multi-turn joint; task positions within 1 km of the base.
LENGTH = Interval(0.0, 100.0, "m", open_below=True)
COM = Interval(0.0, 100.0, "m")
ANGLE = Interval(-100.0, 100.0, "rad")
POSITION = Interval(-1e3, 1e3, "m")
ORIENTATION_OFFSET = Interval(-360.0, 360.0, "deg")
JOINT_VELOCITY = Interval(-1e3, 1e3, "rad/s")      # 1e3 rad/s is about 9500 rpm
INTEGRATOR_STATE = Interval(-1e6, 1e6)             # w(0) of (21)
JACOBIAN_ERROR = Interval(0.0, 1e4, "m", open_below=True)  # p of (32); ‖J − Ĵ‖ < 2e3 here
# Dynamics: 100 t per link; 1e5 kg m^2 is a 100 t mass at 1 m; |g| up to 100 times Earth's.
MASS = Interval(0.0, 1e5, "kg", open_below=True)
INERTIA = Interval(0.0, 1e5, "kg m^2")
GRAVITY = Interval(-1e3, 1e3, "m/s^2")
# A URDF link's centre of mass may lie behind its joint or off the line of the link; its
# tip point is anywhere in the tip link's frame (as far as the links are long).
COM_OFFSET = Interval(-100.0, 100.0, "m")
TIP_OFFSET = Interval(-100.0, 100.0, "m")
# Controller: gains up to 1e9 (the paper's are 1 to 30); τ̄ up to 1e7 N m, beyond any
# joint actuator.
GAIN = Interval(0.0, 1e9, open_below=True)        # scalar and diagonal gains
GAIN_ENTRY = Interval(-1e9, 1e9)                   # entries of a full gain matrix
ALPHA = Interval(0.0, 1e6, open_below=True)
SLOPE = Interval(0.0, 1e9, open_below=True)        # ρ and m of Definition 1
ZONE = Interval(0.0, 1e6, open_below=True)         # ε of Definition 1
TORQUE_LIMIT = Interval(0.0, 1e7, "N m", open_below=True)
GRAVITY_SCALE = Interval(0.0, 100.0)
BACK_CALCULATION_GAIN = Interval(0.0, 1e6, "1/s", open_below=True)
# Ω: constraint a·q ≥ b; |det J| of 100 m links is at most 1e4 m^2.
CONSTRAINT_COEFFICIENT = Interval(-1e6, 1e6)
CONSTRAINT_BOUND = Interval(-1e9, 1e9, "rad")
SINGULARITY_MARGIN = Interval(0.0, 1e4)
# Verification
RELATIVE_TOLERANCE = Interval(0.0, 1.0, open_below=True)
ACTUATOR_MARGIN = Interval(0.0, 1e7, "N m", open_below=True)   # δ of (52), as τ̄
DISTURBANCE_BOUND = Interval(0.0, 1e7, "N m")
BOX_BUDGET = (1, 10_000_000)     # counts [lo, hi]; 500 times the default 20000
MULTISTART = (1, 10_000)
# Simulation: integrator tolerances between near machine precision and 10 %.
DURATION = Interval(0.0, 1e4, "s", open_below=True)
SOLVER_TOLERANCE = Interval(1e-14, 1e-1)
SEED = (0, 2**32 - 1)
FREQUENCY = Interval(0.0, 1e4, "Hz", open_below=True)
SAMPLE_RATE = Interval(0.0, 1e6, "Hz", open_below=True)
FRICTION_STIFFNESS = Interval(0.0, 1e9, "N m/rad", open_below=True)   # σ0
FRICTION_DAMPING = Interval(0.0, 1e6, "N m s/rad", open_below=True)   # σ1
VISCOUS_FRICTION = Interval(0.0, 1e6, "N m s/rad")                    # σ2
FRICTION_LEVEL = Interval(0.0, 1e7, "N m", open_below=True)           # f_c, f_s, as τ̄
STRIBECK_VELOCITY = Interval(0.0, 1e3, "rad/s", open_below=True)
DISTURBANCE_AMPLITUDE = Interval(0.0, 1e7, "N m")
ANGLE_NOISE = Interval(0.0, 100.0, "rad")
VELOCITY_NOISE = Interval(0.0, 1e3, "rad/s")
POSITION_NOISE = Interval(0.0, 1e3, "m")
RELATIVE_ERROR = Interval(0.0, 1.0)                # campaign: std of l̂_i / l_i
ORIENTATION_STD = Interval(0.0, 360.0, "deg")
Q0_SPREAD = Interval(0.0, 100.0, "rad")
CAMPAIGN_RUNS = (0, 100_000)
MAP_RESOLUTION = (2, 2000)
# Closed-loop stability: the searched joint box, the region of attraction's velocity and
# integrator bounds, the basin grid.
STABILITY_ANGLE = Interval(-20.0, 20.0, "rad")
STABILITY_SPEED = Interval(0.0, 1e3, "rad/s", open_below=True)
STABILITY_INTEGRATOR = Interval(0.0, 1e6, open_below=True)
BASIN_RESOLUTION = (2, 200)
BASIN_TOLERANCE = Interval(0.0, 1e3, "m", open_below=True)
# Text
MAX_NAME_CHARS = 200
MAX_DESCRIPTION_CHARS = 5000
MAX_PATH_CHARS = 4096            # PATH_MAX of Linux


# Field types: each checks its value and says what is allowed -------------------------

class _Invalid(ValueError):
    """A value a field does not allow; the message says what is allowed and what came."""


def _invalid(allowed: str, value: Any, detail: str = "") -> _Invalid:
    return _Invalid(f"must be {allowed}; got {_show(value)}" + (f" ({detail})" if detail
                                                               else ""))


def _show(value: Any, limit: int = 80) -> str:
    """``value`` as TOML would spell it, at most ``limit`` characters, unprintable
    characters escaped."""
    text = _toml_text(value, limit)
    text = "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in text[:limit + 1])
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _toml_text(value: Any, limit: int) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value[:limit], ensure_ascii=False)
    if isinstance(value, (int, np.integer)):
        return str(value) if abs(value) < 10 ** limit else f"an integer of over {limit} digits"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (tuple, list)):
        parts, size = [], 0
        for v in value:
            parts.append(_toml_text(v, limit))
            size += len(parts[-1]) + 2
            if size > limit:
                break
        return "[" + ", ".join(parts) + "]"
    if isinstance(value, dict):
        return "a table"
    return str(value)[:limit]


def _kind(value: Any) -> str:
    """What a value is, in TOML's words."""
    for types, name in (((bool, np.bool_), "a boolean"), (str, "a string"),
                        ((int, np.integer), "an integer"), ((float, np.floating), "a float"),
                        ((tuple, list), "a list"), (dict, "a table")):
        if isinstance(value, types):
            return name
    return f"a {type(value).__name__}"   # a TOML date or time


class _NotAllowed(Exception):
    """Why one number is not allowed (a short phrase)."""


def _number(value: Any, interval: Interval, allow_inf: bool = False) -> float:
    """``value`` as a float if it is a number in ``interval`` (or inf when allowed)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, np.integer, float, np.floating)):
        raise _NotAllowed(f"{_kind(value)}, not a number")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range
        raise _NotAllowed("out of range") from None
    if allow_inf and x == math.inf:
        return x
    if not math.isfinite(x):
        raise _NotAllowed("not a finite number")
    if x not in interval:
        raise _NotAllowed("out of range")
    return x


def _numbers(value: tuple, interval: Interval, allow_inf: bool = False) -> tuple[float, ...]:
    out = []
    for k, v in enumerate(value):
        try:
            out.append(_number(v, interval, allow_inf))
        except _NotAllowed as why:
            raise _NotAllowed(f"entry {k} is {_show(v)}: {why}") from None
    return tuple(out)


def _detail(why: _NotAllowed) -> str:
    # for a single number "out of range" repeats what the message already says
    return "" if str(why) == "out of range" else str(why)


def _joints(info: ValidationInfo) -> int | None:
    """The number of joints, when parse_config could tell it from kinematics.lengths."""
    return (info.context or {}).get("joints")


def number_in(interval: Interval, *, allow_inf: bool = False):
    """A number in ``interval`` (TOML integer or float)."""
    allowed = f"a number in {interval}" + (" or inf" if allow_inf else "")

    def check(value):
        try:
            return _number(value, interval, allow_inf)
        except _NotAllowed as why:
            raise _invalid(allowed, value, _detail(why)) from None
    return Annotated[Any, PlainValidator(check)]


def vector_in(interval: Interval, entries: str = "one per joint", *, sized: bool = True):
    """A list of numbers in ``interval``; ``sized``: n of them (checked by Config)."""
    def check(value, info: ValidationInfo):
        n = _joints(info) if sized else None
        allowed = f"a list of {f'{n} ' if n else ''}numbers in {interval} ({entries})"
        if not isinstance(value, tuple):
            raise _invalid(allowed, value)
        try:
            return _numbers(value, interval)
        except _NotAllowed as why:
            raise _invalid(allowed, value, str(why)) from None
    return Annotated[Any, PlainValidator(check)]


def per_joint_in(interval: Interval, *, allow_inf: bool = False):
    """A number in ``interval`` (the same on every axis) or a list of them, one per joint."""
    def check(value, info: ValidationInfo):
        n = _joints(info)
        allowed = (f"a number in {interval}{' or inf' if allow_inf else ''}, or a list of "
                   f"{f'{n} ' if n else ''}such numbers (one per joint)")
        try:
            if isinstance(value, tuple) and value:
                return _numbers(value, interval, allow_inf)
            return _number(value, interval, allow_inf)
        except _NotAllowed as why:
            raise _invalid(allowed, value, _detail(why)) from None
    return Annotated[Any, PlainValidator(check)]


def pair_in(interval: Interval, what: str):
    """A list of two numbers in ``interval``."""
    allowed = f"a list of 2 numbers in {interval} ({what})"

    def check(value):
        if not (isinstance(value, tuple) and len(value) == 2):
            raise _invalid(allowed, value)
        try:
            return _numbers(value, interval)
        except _NotAllowed as why:
            raise _invalid(allowed, value, str(why)) from None
    return Annotated[Any, PlainValidator(check)]


def _gravity(value):
    """The gravity acceleration: 2 numbers in the task frame, or 3 in the frame of a URDF's
    root link (which of the two the model needs is checked by :class:`Arm`)."""
    allowed = (f"a list of 2 numbers in {GRAVITY} (the gravity acceleration in the task "
               f"frame), or of 3 (x, y, z in the frame of the URDF's root link) with "
               f"arm.model = \"urdf\"")
    if not (isinstance(value, tuple) and len(value) in (2, 3)):
        raise _invalid(allowed, value)
    try:
        return _numbers(value, GRAVITY)
    except _NotAllowed as why:
        raise _invalid(allowed, value, str(why)) from None


GravityVector = Annotated[Any, PlainValidator(_gravity)]


def _joint_signs(value, info: ValidationInfo):
    n = _joints(info)
    allowed = f"a list of {f'{n} ' if n else ''}signs, 1 or -1 (one per joint)"
    if not (isinstance(value, tuple) and all(
            isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
            and v in (1, -1) for v in value)):
        raise _invalid(allowed, value)
    return tuple(int(v) for v in value)


def _joint_limits(value, info: ValidationInfo):
    n = _joints(info)
    allowed = (f"a list of {f'{n} ' if n else ''}joint limits in {ANGLE}, or None where "
               f"the URDF gives none (one per joint)")
    if not isinstance(value, tuple):
        raise _invalid(allowed, value)
    try:
        return tuple(None if v is None else _number(v, ANGLE) for v in value)
    except _NotAllowed as why:
        raise _invalid(allowed, value, str(why)) from None


def _names(value):
    allowed = "a list of URDF element names"
    if not isinstance(value, tuple):
        raise _invalid(allowed, value)
    return tuple(_text(v, allowed, MAX_NAME_CHARS) for v in value)


JointSigns = Annotated[Any, PlainValidator(_joint_signs)]
JointLimits = Annotated[Any, PlainValidator(_joint_limits)]
ElementNames = Annotated[Any, PlainValidator(_names)]


def count_in(lo: int, hi: int):
    """An integer in [lo, hi]: never a boolean, a float (1e9) or a string."""
    allowed = f"an integer in [{lo}, {hi}]"

    def check(value):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise _invalid(allowed, value, f"{_kind(value)}, not an integer")
        if not lo <= value <= hi:
            raise _invalid(allowed, value)
        return int(value)
    return Annotated[Any, PlainValidator(check)]


def _flag(value):
    if isinstance(value, bool):
        return value
    raise _invalid("true or false", value)


Flag = Annotated[Any, PlainValidator(_flag)]

# C0 controls except tab and newline, DEL, C1 controls
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def _text(value: Any, allowed: str, max_chars: int | None = None) -> str:
    if not isinstance(value, str):
        raise _invalid(allowed, value)
    if max_chars is not None and len(value) > max_chars:
        raise _Invalid(f"must be {allowed}; got {len(value)} characters")
    bad = _CONTROL.search(value)
    if bad:
        raise _invalid(allowed, value, f"control character U+{ord(bad.group()):04X} at "
                                       f"position {bad.start()}")
    return value


def text_up_to(max_chars: int):
    """Free text of at most ``max_chars`` characters without control characters (tab and
    newline allowed): it is shown in the report and the PDF."""
    allowed = (f"text of at most {max_chars} characters without control characters "
               f"(tab and newline are allowed)")
    return Annotated[Any, PlainValidator(lambda value: _text(value, allowed, max_chars))]


def _formula_vector(value, info: ValidationInfo):
    n = _joints(info)
    allowed = f"a list of {f'{n} ' if n else ''}formula strings (one per joint)"
    if not isinstance(value, tuple):
        raise _invalid(allowed, value)
    return tuple(_text(v, allowed) for v in value)


def _formula_matrix(value, info: ValidationInfo):
    n = _joints(info) or "n"
    allowed = f"a {n}x{n} matrix of formula strings (a list of {n} rows of {n})"
    if not (isinstance(value, tuple) and all(isinstance(r, tuple) for r in value)):
        raise _invalid(allowed, value)
    return tuple(tuple(_text(v, allowed) for v in row) for row in value)


FormulaVector = Annotated[Any, PlainValidator(_formula_vector)]
FormulaMatrix = Annotated[Any, PlainValidator(_formula_matrix)]


def _gain_allowed(n: int | str) -> str:
    return (f"a positive number, a list of {n} positive numbers, or a {n}x{n} symmetric "
            f"positive definite matrix (a list of {n} rows), with every entry at most "
            f"{_fmt(GAIN.hi)} in magnitude")


def _gain(value, info: ValidationInfo):
    """A gain as given: a positive number, a tuple (diagonal) or a tuple of rows. Its size,
    symmetry and definiteness are checked by :func:`gain_matrix` once n is known."""
    allowed = _gain_allowed(_joints(info) or "n")
    try:
        if not isinstance(value, tuple):
            return _number(value, GAIN)
        if not value:
            raise _NotAllowed("an empty list")
        rows = [isinstance(v, tuple) for v in value]
        if not any(rows):
            return _numbers(value, GAIN)
        if not all(rows):
            raise _NotAllowed("numbers and rows mixed")
        for k, row in enumerate(value):
            if len(row) != len(value):
                raise _NotAllowed(f"row {k} has {len(row)} entries, not {len(value)}")
        return tuple(_numbers(row, GAIN_ENTRY) for row in value)
    except _NotAllowed as why:
        raise _invalid(allowed, value, _detail(why)) from None


def _jacobian_error(value):
    if isinstance(value, str) and value == "derive":
        return value
    allowed = f'a number in {JACOBIAN_ERROR}, or "derive" to bound it over Ω'
    try:
        return _number(value, JACOBIAN_ERROR)
    except _NotAllowed as why:
        # "derive" is a string too: "a string, not a number" would mislead
        raise _invalid(allowed, value, "" if isinstance(value, str) else _detail(why)) \
            from None


Gain = Annotated[Any, PlainValidator(_gain)]
JacobianErrorBound = Annotated[Any, PlainValidator(_jacobian_error)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Kinematics(_Section):
    """True kinematics of the planar arm; the task position x is measured with these.

    ``convention = "paper"`` is Section 4's: x = Σ l_i sin θ_i, y = Σ l_i cos θ_i (θ from the
    +y axis towards +x); ``"standard"``: x = Σ l_i cos θ_i, y = Σ l_i sin θ_i. θ_i = q_i for
    absolute angles, θ_i = q_1 + ... + q_i for relative ones. The task coordinates are (x) for
    one link, (x, y) for two, (x, y, θ_n) for three.
    """

    lengths: vector_in(LENGTH)                       # l_i [m]
    angles: Literal["absolute", "relative"] = "absolute"
    convention: Literal["paper", "standard"] = "paper"


class Estimate(_Section):
    """The controller's kinematic model, which gives Ĵ(q) (Fig. 3)."""

    lengths: vector_in(LENGTH)                       # l̂_i [m], Fig. 3(a)
    orientation_offset_deg: number_in(ORIENTATION_OFFSET) = 0.0  # Δθ [deg], Fig. 3(b)
    jacobian_printed: FormulaMatrix | None = None    # a printed Ĵ(q) to check
    jacobian_source: Literal["derived", "printed"] = "derived"  # the Ĵ the controller uses
    p: JacobianErrorBound = "derive"                 # bound (32) on ‖J − Ĵ‖ over Ω

    @model_validator(mode="after")
    def _printed_present(self):
        if self.jacobian_source == "printed" and self.jacobian_printed is None:
            raise _keyed("jacobian_source", "\"printed\" needs estimate.jacobian_printed")
        return self


class UrdfChain(_Section):
    """The planar arm a URDF reduces to (:func:`rnpid_verify.urdf.planar_chain`), written
    into ``arm.chain`` when the configuration is read; never written by hand.

    The task frame has its origin on the axis of the first joint and the unit axes ``u``,
    ``v`` (in the frame of ``base_link``, with u × v = ``axis``, the first joint's axis).
    Link i runs from joint i to joint i + 1 (the last to the tip point): ``lengths`` l_i [m]
    and the angle θ_i = ``angle_offsets``_i + Σ_{k≤i} ``joint_signs``_k q_k [rad] of that
    segment in the task frame, q_k being the URDF's joint positions; so the arm is the
    ``relative``/``standard`` planar arm with these offsets and signs. Body i (the links that
    joint i moves, fixed joints merged) has mass ``masses``_i [kg], its centre of mass
    ``com``_i along and ``com_lateral``_i across the segment from joint i [m], and the moment
    of inertia ``inertias``_i about the axis through its centre of mass [kg m^2].
    ``gravity`` is the gravity acceleration in the task frame [m/s^2], ``q_lower`` /
    ``q_upper`` the URDF's joint limits [rad] (None for a continuous joint).
    """

    robot: text_up_to(MAX_NAME_CHARS)
    sha256: text_up_to(64)                           # of the URDF file's bytes
    base_link: text_up_to(MAX_NAME_CHARS)
    tip_link: text_up_to(MAX_NAME_CHARS)
    joints: ElementNames                             # the revolute/continuous joints
    links: ElementNames                              # the child link of each joint
    axis: vector_in(Interval(-1.0, 1.0), "x, y, z in the frame of base_link", sized=False)
    u: vector_in(Interval(-1.0, 1.0), "x, y, z in the frame of base_link", sized=False)
    v: vector_in(Interval(-1.0, 1.0), "x, y, z in the frame of base_link", sized=False)
    origin: vector_in(POSITION, "x, y, z in the frame of base_link", sized=False)
    lengths: vector_in(LENGTH)                       # l_i [m]
    angle_offsets: vector_in(ANGLE)                  # β_i [rad]
    joint_signs: JointSigns                          # s_k
    masses: vector_in(MASS)                          # m_i [kg]
    com: vector_in(COM_OFFSET)                       # along segment i [m]
    com_lateral: vector_in(COM_OFFSET)               # across segment i [m]
    inertias: vector_in(INERTIA)                     # about the centre of mass [kg m^2]
    gravity: pair_in(GRAVITY, "the gravity acceleration in the task frame")
    q_lower: JointLimits                             # [rad]
    q_upper: JointLimits                             # [rad]

    @property
    def limited(self) -> bool:
        """Whether the URDF limits every joint (so that its limits can be Ω)."""
        return None not in self.q_lower and None not in self.q_upper


class Arm(_Section):
    """Dynamics (3): physical link parameters, M(q) and g(q) as formulas in q1..qn, or a
    URDF file.

    With ``model = "matrices"`` the formulas may use q1..qn (and dq1..dqn in ``C_printed``).
    C(q, q̇) is always recomputed from the Christoffel symbols of M; a printed C is checked
    against it and, with ``C_source = "printed"``, used instead. With ``model = "urdf"``,
    ``urdf`` is the file (relative to the configuration's folder), ``base_link`` and
    ``tip_link`` the ends of the chain (default: the root link and the single leaf below
    it), ``tip_offset`` the end effector in the tip link's frame [m] (default its origin)
    and ``gravity`` is given in the frame of the URDF's root link (default (0, 0, −9.81));
    ``chain`` holds what the file reduces to (:class:`UrdfChain`).
    """

    model: Literal["planar", "matrices", "urdf"]
    masses: vector_in(MASS) | None = None            # m_i [kg]
    com: vector_in(COM) | None = None                # centre of mass along link i [m]
    inertias: vector_in(INERTIA) | None = None       # I_i about the centre of mass [kg m^2]
    gravity: GravityVector = (0.0, 9.8)              # [m/s^2]; (0, 0, -9.81) for a URDF
    M: FormulaMatrix | None = None
    g: FormulaVector | None = None
    C_printed: FormulaMatrix | None = None
    C_source: Literal["christoffel", "printed"] = "christoffel"
    urdf: text_up_to(MAX_PATH_CHARS) | None = None   # path of the URDF file
    base_link: text_up_to(MAX_NAME_CHARS) | None = None
    tip_link: text_up_to(MAX_NAME_CHARS) | None = None
    tip_offset: vector_in(TIP_OFFSET, "x, y, z in the frame of arm.tip_link",
                          sized=False) | None = None  # [m]
    chain: UrdfChain | None = None

    @model_validator(mode="before")
    @classmethod
    def _urdf_gravity(cls, data):
        # A URDF's world has z up (ROS REP 103): its gravity is (0, 0, -9.81) by default.
        if isinstance(data, dict) and data.get("model") == "urdf" and "gravity" not in data:
            return {**data, "gravity": URDF_GRAVITY}
        return data

    @model_validator(mode="after")
    def _parts_present(self):
        needs = {"planar": ("masses", "com", "inertias"), "matrices": ("M", "g"),
                 "urdf": ("urdf",)}
        allows = needs | {"urdf": ("urdf", "base_link", "tip_link", "tip_offset", "chain")}
        for key in needs[self.model]:
            if getattr(self, key) is None:
                raise _keyed(key, f"required when arm.model = \"{self.model}\"")
        for model, keys in allows.items():
            for key in keys:
                if model != self.model and getattr(self, key) is not None:
                    raise _keyed(key, f"only allowed when arm.model = \"{model}\"")
        if self.model == "urdf" and len(self.gravity) != 3:
            raise _keyed("gravity", f"must be 3 numbers (x, y, z in the frame of the URDF's "
                                    f"root link) with arm.model = \"urdf\"; got "
                                    f"{_show(self.gravity)}")
        if self.model != "urdf" and len(self.gravity) != 2:
            raise _keyed("gravity", f"must be 2 numbers (the task frame) with arm.model = "
                                    f"\"{self.model}\"; 3 are for arm.model = \"urdf\"; got "
                                    f"{_show(self.gravity)}")
        if self.tip_offset is not None and len(self.tip_offset) != 3:
            raise _keyed("tip_offset", f"must be 3 numbers (x, y, z in the frame of "
                                       f"arm.tip_link); got {_show(self.tip_offset)}")
        if self.C_source == "printed" and self.C_printed is None:
            raise _keyed("C_source", "\"printed\" needs arm.C_printed")
        return self


URDF_GRAVITY = (0.0, 0.0, -9.81)   # [m/s^2] in a URDF's root frame, z up


class Task(_Section):
    """Set point x_d and initial state: joint angles q0, or a task position x0 plus the
    inverse-kinematics branch (the sign of the elbow angle θ_2 − θ_1 for two links)."""

    x_d: vector_in(POSITION, "one per task coordinate")  # desired posture x_d [m]
    q0: vector_in(ANGLE) | None = None               # q(0) [rad]
    x0: vector_in(POSITION, "one per task coordinate") | None = None  # x(0) [m]
    ik_branch: Literal["positive", "negative"] | None = None
    qd0: vector_in(JOINT_VELOCITY) | None = None     # q̇(0) [rad/s], default 0
    w0: vector_in(INTEGRATOR_STATE) | None = None    # w(0) of (21), default 0

    @model_validator(mode="after")
    def _one_initial_state(self):
        if (self.q0 is None) == (self.x0 is None):
            raise _keyed("q0", "give exactly one of task.q0 and task.x0")
        if self.x0 is not None and self.ik_branch is None:
            raise _keyed("ik_branch", "required with task.x0 (\"positive\" or \"negative\")")
        return self


class HalfSpace(_Section):
    """The half-space a·q ≥ b of joint space."""

    a: vector_in(CONSTRAINT_COEFFICIENT)
    b: number_in(CONSTRAINT_BOUND)


class Workspace(_Section):
    """Ω (Assumption 1): the points q of the box [q_lower, q_upper] [rad] that satisfy every
    linear constraint a·q ≥ b and, when ``singularity_margin`` m > 0, |det J(q)| ≥ m and
    |det Ĵ(q)| ≥ m. With m = 0 the tool must prove J and Ĵ nonsingular on all of Ω."""

    q_lower: vector_in(ANGLE)
    q_upper: vector_in(ANGLE)
    constraints: tuple[HalfSpace, ...] = ()
    singularity_margin: number_in(SINGULARITY_MARGIN) = 0.0

    @model_validator(mode="after")
    def _ordered(self):
        if len(self.q_lower) != len(self.q_upper):
            raise _keyed("q_upper", "must have as many entries as workspace.q_lower")
        for i, (lo, hi) in enumerate(zip(self.q_lower, self.q_upper)):
            if not lo < hi:
                raise _keyed("q_upper", f"entry {i} ({hi}) must exceed q_lower ({lo})")
        return self


class Shaping(_Section):
    """A function vector of Definition 1: s_i(x) of a given shape with slope ρ_i at 0 and
    linear zone |x| < ε_i. ``saturation``: ρ sat(x, ε); ``tanh``: ρ ε tanh(x / ε);
    ``sine`` (Arimoto): (2ρε/π) sin(πx / 2ε) inside the zone, ±2ρε/π outside.
    m_i defaults to the largest value Definition 1 allows for the shape (ρ, ρ tanh 1, 2ρ/π).
    """

    shape: Literal["saturation", "tanh", "sine"] = "saturation"
    rho: per_joint_in(SLOPE)                         # ρ_i
    eps: per_joint_in(ZONE)                          # ε_i
    m: per_joint_in(SLOPE) | None = None             # m_i


class IntegralShaping(Shaping):
    """s_I of (23): as :class:`Shaping`, and ε_I = inf is the unbounded integral (Sch.-B)."""

    eps: per_joint_in(ZONE, allow_inf=True)          # ε_I,i


class GravityEstimate(_Section):
    """ĝ(q) of (51): the model's g(q) times a scale (1 = exact compensation)."""

    scale: number_in(GRAVITY_SCALE) = 1.0


class Controller(_Section):
    """The control law and its parameters.

    ``law``: ``rnpid`` (20)/(21); ``rnpid_simplified`` (46); ``rnpid_gravity`` (51);
    ``npid_unbounded`` (Sch.-B: ε_I = ∞); ``npid_back_calculation`` and
    ``npid_conditional_integration`` (classical anti-windup on the same NPID).
    """

    law: Literal["rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded",
                 "npid_back_calculation", "npid_conditional_integration"] = "rnpid"
    K_p: Gain
    K_v: Gain
    K_I: Gain
    alpha: number_in(ALPHA)                          # α
    s: Shaping                                       # s(·), (22)
    s_I: IntegralShaping                             # s_I(·), (23); ε_I may be inf
    tau_max: per_joint_in(TORQUE_LIMIT)              # τ̄_i [N m], (17)
    gravity_estimate: GravityEstimate = GravityEstimate()
    back_calculation_gain: number_in(BACK_CALCULATION_GAIN) = 5.0  # K_t [1/s]


class Verification(_Section):
    """Settings of the certificate (issue: verification engine)."""

    # target gap (upper - lower) / |upper| per constant
    relative_tolerance: number_in(RELATIVE_TOLERANCE) = 1e-3
    box_budget: count_in(*BOX_BUDGET) = 20000
    multistart: count_in(*MULTISTART) = 64
    delta: per_joint_in(ACTUATOR_MARGIN) = 1.0      # δ of (52)/(53) [N m]
    disturbance_bound: per_joint_in(DISTURBANCE_BOUND) = 0.0  # |τ_d,i| of (47)-(49) [N m]
    T_s_set: Literal["decoupled", "coupled"] = "decoupled"
    kv_term_33: Literal["printed", "alpha"] = "printed"  # K_v term of (33)/(37): as printed or α·
    mu_bar_form: Literal["norm", "componentwise"] = "norm"
    k_j_form: Literal["transpose", "printed"] = "transpose"
    actuator_margin_form: Literal["worst_case", "printed"] = "worst_case"


class LuGre(_Section):
    """LuGre friction per joint, Section 4 (56)."""

    sigma0: number_in(FRICTION_STIFFNESS) = 1e5            # σ0 [N m / rad]
    sigma1: number_in(FRICTION_DAMPING) = math.sqrt(1e5)   # σ1 [N m s / rad]
    sigma2: number_in(VISCOUS_FRICTION) = 0.4              # σ2 [N m s / rad]
    f_c: number_in(FRICTION_LEVEL) = 4.0                   # Coulomb level [N m]
    f_s: number_in(FRICTION_LEVEL) = 6.0                   # stiction level [N m]
    v_s: number_in(STRIBECK_VELOCITY) = 0.001              # Stribeck velocity [rad/s]


class Disturbance(_Section):
    """τ_d(t) of Section 4: random on joint 1, square wave plus chirp on joint 2.

    The paper gives no chirp parameters; these defaults (1 N m, 0.1 to 2 Hz over 20 s) are the
    project's choice. An amplitude left out is the paper's pattern on any number of joints
    (1 N m on joint 1, resp. 2, and 0 on the others: :meth:`amplitudes`); one given lists
    n numbers (or one, for every joint).
    """

    # [N m] per joint; None: the paper's pattern (random_std: variance 1 (N m)^2 on joint 1;
    # square wave and chirp of 1 N m on joint 2)
    random_std: vector_in(DISTURBANCE_AMPLITUDE, sized=False) | None = None
    square_amplitude: vector_in(DISTURBANCE_AMPLITUDE, sized=False) | None = None
    square_frequency: number_in(FREQUENCY) = 0.5                     # [Hz]
    chirp_amplitude: vector_in(DISTURBANCE_AMPLITUDE, sized=False) | None = None
    chirp_f0: number_in(FREQUENCY) = 0.1                             # [Hz]
    chirp_f1: number_in(FREQUENCY) = 2.0                             # [Hz]
    chirp_duration: number_in(DURATION) = 20.0                       # [s]
    sample_rate: number_in(SAMPLE_RATE) = 1000.0                     # [Hz] of the random part

    def amplitudes(self, n: int) -> dict[str, np.ndarray]:
        """``random_std``, ``square_amplitude`` and ``chirp_amplitude`` for n joints: as
        given (n numbers, or one for every joint), or for one left out the paper's
        pattern."""
        out = {}
        for name, joint in _PAPER_DISTURBANCE_JOINT.items():
            value = getattr(self, name)
            if value is None:
                out[name] = np.where(np.arange(n) == joint, 1.0, 0.0)
            else:
                out[name] = per_axis(value, n, f"simulation.disturbance.{name}")
        return out


# The joint (0-based) of each part of Section 4's τ_d, 1 N m there and 0 on the others.
_PAPER_DISTURBANCE_JOINT = {"random_std": 0, "square_amplitude": 1, "chirp_amplitude": 1}


class Noise(_Section):
    """Zero-mean Gaussian measurement noise on the measured signals (standard deviations)."""

    q_std: number_in(ANGLE_NOISE) = 1e-4          # [rad]
    qd_std: number_in(VELOCITY_NOISE) = 1e-3      # [rad/s]
    x_std: number_in(POSITION_NOISE) = 1e-4       # [m]
    sample_rate: number_in(SAMPLE_RATE) = 1000.0  # [Hz]


class Campaign(_Section):
    """A Monte-Carlo campaign of the configured law (0 runs: none)."""

    runs: count_in(*CAMPAIGN_RUNS) = 0
    length_error: number_in(RELATIVE_ERROR) = 0.05           # relative std of each l̂_i
    orientation_std_deg: number_in(ORIENTATION_STD) = 2.0    # std of the offset Δθ [deg]
    q0_spread: number_in(Q0_SPREAD) = 0.05   # each q_i(0) shifted by U(−spread, spread) [rad]
    scenario: Literal["nominal", "perturbed"] = "perturbed"


class Simulation(_Section):
    t_final: number_in(DURATION) = 20.0                 # [s]
    dt_output: number_in(DURATION) = 0.001              # output grid [s]
    schemes: tuple[Literal["rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded",
                           "npid_back_calculation", "npid_conditional_integration"], ...] = (
        "rnpid_simplified", "npid_unbounded", "npid_back_calculation",
        "npid_conditional_integration")
    scenarios: tuple[Literal["nominal", "perturbed"], ...] = ("nominal", "perturbed")
    seed: count_in(*SEED) = 0
    rtol: number_in(SOLVER_TOLERANCE) = 1e-8
    atol: number_in(SOLVER_TOLERANCE) = 1e-10
    lugre: LuGre = LuGre()
    disturbance: Disturbance = Disturbance()
    noise: Noise = Noise()
    campaign: Campaign = Campaign()


class Maps(_Section):
    enabled: Flag = True
    resolution: count_in(*MAP_RESOLUTION) = 100
    # Axis ranges; None: derived from the certificate's constants, centred on the design
    # (see rnpid_verify.design.maps.map_ranges).
    K_p_range: pair_in(GAIN, "[low, high]") | None = None
    K_v_range: pair_in(GAIN, "[low, high]") | None = None
    K_I_range: pair_in(GAIN, "[low, high]") | None = None
    eps_I_range: pair_in(ZONE, "[low, high]") | None = None

    @model_validator(mode="after")
    def _ordered_ranges(self):
        for key in ("K_p_range", "K_v_range", "K_I_range", "eps_I_range"):
            r = getattr(self, key)
            if r is not None and not r[0] < r[1]:
                raise _keyed(key, f"the lower end ({r[0]}) must be below the upper ({r[1]})")
        return self


class Stability(_Section):
    """The closed-loop stage, independent of Theorem 1 (rnpid_verify.stability).

    ``joint_lower``/``joint_upper``: the joint box searched for resting points [rad]
    (default one turn of every joint, [−π, π]); ``velocity_bound`` [rad/s] and
    ``integrator_bound`` (|w − w_e| in the units of w) bound the region of attraction's
    ellipsoid beside Ω; ``box_budget`` caps each branch and bound; ``basin_resolution``
    starts per axis of the basin map, run for ``basin_t_final`` seconds (None: five times
    the slowest proved time constant, within [20, 600] s); a start has converged when its
    final task error is below ``basin_tolerance`` [m].
    """

    enabled: Flag = True
    joint_lower: per_joint_in(STABILITY_ANGLE) = -math.pi
    joint_upper: per_joint_in(STABILITY_ANGLE) = math.pi
    velocity_bound: number_in(STABILITY_SPEED) = 2.0
    integrator_bound: number_in(STABILITY_INTEGRATOR) = 1.0
    box_budget: count_in(*BOX_BUDGET) = 5000
    basin_resolution: count_in(*BASIN_RESOLUTION) = 21
    basin_t_final: number_in(DURATION) | None = None
    basin_tolerance: number_in(BASIN_TOLERANCE) = 1e-3

    @model_validator(mode="after")
    def _ordered_box(self):
        lo, hi = np.broadcast_arrays(np.asarray(self.joint_lower, float),
                                     np.asarray(self.joint_upper, float))
        if not np.all(lo < hi):
            raise _keyed("joint_lower", f"every entry must be below stability.joint_upper "
                                        f"({list(self.joint_upper)}); got {list(self.joint_lower)}")
        return self


class Report(_Section):
    title: text_up_to(MAX_NAME_CHARS) | None = None
    html: Flag = True
    pdf: Flag = True


class Config(_Section):
    """The whole configuration. ``n`` is the number of joints."""

    name: text_up_to(MAX_NAME_CHARS) = "rnpid-verify run"
    description: text_up_to(MAX_DESCRIPTION_CHARS) = ""
    kinematics: Kinematics
    estimate: Estimate
    arm: Arm
    task: Task
    workspace: Workspace
    controller: Controller
    verify: Verification = Verification()
    simulation: Simulation = Simulation()
    maps: Maps = Maps()
    stability: Stability = Stability()
    report: Report = Report()

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """Validate a mapping of sections (as TOML reads it) into a Config: the same checks
        as :func:`parse_config`, errors a :class:`~rnpid_verify.errors.ConfigError` naming
        the key."""
        return parse_config(data)

    @property
    def n(self) -> int:
        return len(self.kinematics.lengths)

    @model_validator(mode="after")
    def _shapes(self):
        n = self.n
        if not 1 <= n <= 3:
            raise _keyed("kinematics.lengths", f"planar arms with 1 to 3 links are supported, "
                                               f"got {n}")
        _check_len("estimate.lengths", self.estimate.lengths, n)
        for key in ("masses", "com", "inertias"):
            if getattr(self.arm, key) is not None:
                _check_len(f"arm.{key}", getattr(self.arm, key), n)
        if self.arm.model == "urdf":
            _check_urdf_chain(self.arm.chain, self.kinematics)
        if self.arm.M is not None:
            _check_square("arm.M", self.arm.M, n)
            _check_len("arm.g", self.arm.g, n)
        if self.arm.C_printed is not None:
            _check_square("arm.C_printed", self.arm.C_printed, n)
        if self.estimate.jacobian_printed is not None:
            _check_square("estimate.jacobian_printed", self.estimate.jacobian_printed, n)
        _check_len("task.x_d", self.task.x_d, n)
        for key in ("q0", "x0", "qd0", "w0"):
            if getattr(self.task, key) is not None:
                _check_len(f"task.{key}", getattr(self.task, key), n)
        if self.task.x0 is not None and n != 2:
            raise _keyed("task.x0", "an initial task position with an IK branch is supported "
                                    "for two links; give task.q0")
        _check_len("workspace.q_lower", self.workspace.q_lower, n)
        for k, hs in enumerate(self.workspace.constraints):
            _check_len(f"workspace.constraints.{k}.a", hs.a, n)
        for key in ("K_p", "K_v", "K_I"):
            gain_matrix(getattr(self.controller, key), n, f"controller.{key}")
        for key in ("s", "s_I"):
            shp = getattr(self.controller, key)
            for part in ("rho", "eps", "m"):
                if getattr(shp, part) is not None:
                    per_axis(getattr(shp, part), n, f"controller.{key}.{part}")
            m_max = SHAPE_M_FACTOR[shp.shape] * per_axis(shp.rho, n, "")
            if shp.m is not None:
                m = per_axis(shp.m, n, "")
                if np.any(m > m_max * (1 + 1e-12)):
                    raise _keyed(f"controller.{key}.m", f"must be at most "
                                 f"{SHAPE_M_FACTOR[shp.shape]:.6g}·ρ for shape {shp.shape!r} "
                                 f"(Definition 1), got {list(m)} with ρ = {list(m_max)}")
        per_axis(self.controller.tau_max, n, "controller.tau_max")
        per_axis(self.verify.delta, n, "verify.delta")
        per_axis(self.verify.disturbance_bound, n, "verify.disturbance_bound")
        self.disturbance_amplitudes()   # an amplitude given explicitly has n entries
        return self

    # Derived, normalised views used by the rest of the package ------------------------
    def gains(self) -> dict[str, np.ndarray]:
        c = self.controller
        return {k: gain_matrix(getattr(c, k), self.n, f"controller.{k}")
                for k in ("K_p", "K_v", "K_I")}

    def shaping(self, key: str) -> dict[str, Any]:
        """``{"shape", "rho", "eps", "m"}`` of ``controller.s`` or ``controller.s_I`` as
        per-axis arrays (m filled with its default)."""
        shp: Shaping = getattr(self.controller, key)
        rho = per_axis(shp.rho, self.n, "")
        m = per_axis(shp.m, self.n, "") if shp.m is not None else SHAPE_M_FACTOR[shp.shape] * rho
        return {"shape": shp.shape, "rho": rho, "eps": per_axis(shp.eps, self.n, ""), "m": m}

    def vector(self, value) -> np.ndarray:
        return per_axis(value, self.n, "")

    def disturbance_amplitudes(self) -> dict[str, np.ndarray]:
        """:meth:`Disturbance.amplitudes` of this arm."""
        return self.simulation.disturbance.amplitudes(self.n)


SHAPE_M_FACTOR = {"saturation": 1.0, "tanh": math.tanh(1.0), "sine": 2.0 / math.pi}


def per_axis(value, n: int, path: str) -> np.ndarray:
    """A scalar broadcast to n axes, or a length-n vector."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape == (1,):
        return np.full(n, arr[0])
    if arr.shape != (n,):
        raise ConfigError(f"expected a number or {n} numbers (one per joint), got "
                          f"{arr.size}", path)
    return arr


def gain_matrix(value, n: int, path: str) -> np.ndarray:
    """A gain given as a scalar (times I), a diagonal, or a full symmetric positive definite
    matrix."""
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        if len(value) != n or any(len(row) != n for row in value):
            raise ConfigError(f"a full gain matrix must be {n}x{n} (a list of {n} rows of "
                              f"{n}), got {len(value)} rows of "
                              f"{', '.join(str(len(row)) for row in value)}", path)
        mat = np.asarray(value, dtype=float)
        i, j = np.unravel_index(np.argmax(np.abs(mat - mat.T)), mat.shape)
        if mat[i, j] != mat[j, i]:
            raise ConfigError(f"a full gain matrix must be symmetric, got entry [{i}][{j}] = "
                              f"{mat[i, j]:.6g} and [{j}][{i}] = {mat[j, i]:.6g}", path)
    elif isinstance(value, tuple) and len(value) not in (1, n):
        raise ConfigError(f"must be {_gain_allowed(n)}; got a list of {len(value)} numbers",
                          path)
    else:
        mat = np.diag(per_axis(value, n, path))
    eig = np.linalg.eigvalsh(mat)
    if eig.min() <= 0:
        raise ConfigError(f"matrix must be positive definite, got eigenvalue {eig.min():.6g}",
                          path)
    return mat


def _check_urdf_chain(chain: UrdfChain | None, kinematics: Kinematics) -> None:
    """A URDF arm carries the chain its file reduces to, and the kinematics are that
    chain's (the loader writes both; a mapping that changed one of them is refused)."""
    if chain is None:
        raise ConfigError("required with arm.model = \"urdf\"; it is derived from arm.urdf "
                          "when load_config or parse_config_text reads the configuration",
                          "arm.chain")
    n = len(chain.lengths)
    for key in ("joints", "links", "angle_offsets", "joint_signs", "masses", "com",
                "com_lateral", "inertias", "q_lower", "q_upper"):
        _check_len(f"arm.chain.{key}", getattr(chain, key), n)
    for key in ("axis", "u", "v", "origin"):
        if len(getattr(chain, key)) != 3:
            raise ConfigError("expected 3 entries (x, y, z)", f"arm.chain.{key}")
    expected = {"lengths": chain.lengths, "angles": "relative", "convention": "standard"}
    for key, value in expected.items():
        if getattr(kinematics, key) != value:
            raise ConfigError(f"must be {_show(value)}, as arm.urdf gives it (arm.chain); got "
                              f"{_show(getattr(kinematics, key))}", f"kinematics.{key}")


def _check_len(path: str, value, n: int) -> None:
    if len(value) != n:
        raise ConfigError(f"expected {n} entries (one per joint), got {len(value)}", path)


def _check_square(path: str, rows, n: int) -> None:
    if len(rows) != n or any(len(r) != n for r in rows):
        raise ConfigError(f"expected a {n}x{n} matrix (a list of {n} rows of {n})", path)


class _KeyedError(ValueError):
    def __init__(self, path: str, message: str):
        self.path, self.message = path, message
        super().__init__(f"{path}: {message}")


def _keyed(path: str, message: str) -> _KeyedError:
    return _KeyedError(path, message)


def _fields_at(loc: tuple) -> list[str]:
    """Names of the fields of the section that ``loc`` points into (for 'did you mean')."""
    cls: Any = Config
    for part in loc[:-1]:
        if isinstance(part, int):  # an entry of a list of tables (workspace.constraints)
            continue
        field = getattr(cls, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        if get_origin(ann) is tuple:
            ann = get_args(ann)[0]
        cls = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if cls is None:
            return []
    return list(getattr(cls, "model_fields", {}))


# What pydantic's own checks (tables, lists, choices) mean, in the words of a TOML file
_KIND_ALLOWED = {
    "model_type": "a table (a [section] or an inline table { key = value })",
    "model_attributes_type": "a table (a [section] or an inline table { key = value })",
    "dict_type": "a table (a [section] or an inline table { key = value })",
    "tuple_type": "a list",
    "list_type": "a list",
    "string_type": "a string",
    "bool_type": "true or false",
}


def _format_validation_error(exc: ValidationError) -> ConfigError:
    errors = exc.errors(include_url=False)
    # A misspelt key shows up twice (unknown + missing): report the spelling first.
    err = sorted(errors, key=lambda e: e["type"] != "extra_forbidden")[0]
    loc = tuple(err["loc"])
    path = ".".join(str(p) for p in loc)
    kind = err["type"]
    ctx_err = err.get("ctx", {}).get("error")
    if isinstance(ctx_err, _KeyedError):
        inner = ctx_err.path
        full = inner if inner.split(".")[0] in Config.model_fields else (
            f"{path}.{inner}" if path else inner)
        return ConfigError(ctx_err.message, full)
    if isinstance(ctx_err, ConfigError):
        return ConfigError(str(ctx_err.args[0]).split(": ", 1)[-1], ctx_err.path or path)
    if isinstance(ctx_err, _Invalid):
        return ConfigError(str(ctx_err), path)
    if kind == "extra_forbidden":
        key = str(loc[-1])
        close = difflib.get_close_matches(key, _fields_at(loc), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return ConfigError(f"unknown key {key!r}{hint}", path)
    if kind == "missing":
        return ConfigError("required key is missing", path)
    if kind == "literal_error":
        expected = err.get("ctx", {}).get("expected", "").replace("'", '"')  # as TOML
        return ConfigError(f"must be one of {expected}; got {_show(err.get('input'))}", path)
    allowed = _KIND_ALLOWED.get(kind)
    if allowed is not None:
        return ConfigError(f"must be {allowed}; got {_show(err.get('input'))}", path)
    return ConfigError(f"is not allowed here ({err['msg']}); got {_show(err.get('input'))}",
                       path)


def parse_config(data: dict) -> Config:
    """Validate a mapping (as read from TOML) into a :class:`Config`."""
    if not isinstance(data, dict):
        raise ConfigError("the configuration must be a table of sections")
    data = _tuples(data)
    try:
        return Config.model_validate(data, context={"joints": _joint_count(data)})
    except ValidationError as exc:
        raise _format_validation_error(exc) from None
    except _KeyedError as exc:
        raise ConfigError(exc.message, exc.path) from None


def _joint_count(data: dict) -> int | None:
    """n as kinematics.lengths gives it, for the wording of messages (None if unclear)."""
    kinematics = data.get("kinematics")
    lengths = kinematics.get("lengths") if isinstance(kinematics, dict) else None
    if isinstance(lengths, tuple) and 1 <= len(lengths) <= MAX_JOINTS:
        return len(lengths)
    return None


def _tuples(obj, path: tuple = ()):
    """TOML arrays become tuples so that the frozen models hold immutable values. Nesting is
    capped so that no input can exhaust the stack here or in validation."""
    if isinstance(obj, (dict, list, tuple)) and len(path) >= MAX_NESTING:
        raise ConfigError(f"tables and lists are nested more than {MAX_NESTING} levels deep "
                          f"here; a configuration needs at most 4", ".".join(map(str, path)))
    if isinstance(obj, dict):
        return {k: _tuples(v, (*path, k)) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return tuple(_tuples(v, (*path, k)) for k, v in enumerate(obj))
    return obj


_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
               (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISSOCK, "a socket"))


def _require_regular_file(path: Path, mode: int, key: str = "") -> None:
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a regular file")
        raise ConfigError(f"cannot read {path}: it is {kind}, not a regular file", key)


def _read_regular_file(path: Path, limit: int, key: str = "") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; every refusal a ConfigError
    (naming ``key`` when given).

    Pipes and devices are refused before reading (a FIFO or /dev/zero would block or never
    end); the file is opened non-blocking and checked again, in case it was swapped for a
    FIFO after the first check, and at most one byte beyond the limit is read."""
    try:
        info = path.stat()
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}", key) from None
    _require_regular_file(path, info.st_mode, key)
    if info.st_size > limit:
        raise ConfigError(f"{path} is {info.st_size} bytes; the limit is {limit}", key)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
        with os.fdopen(fd, "rb") as fh:
            _require_regular_file(path, os.fstat(fh.fileno()).st_mode, key)
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}", key) from None
    if len(raw) > limit:
        raise ConfigError(f"{path} is more than {limit} bytes; that is the limit", key)
    return raw


def read_config_text(path: str | Path) -> str:
    """Read a config file as UTF-8 text: a regular file of at most MAX_CONFIG_BYTES (see
    :func:`_read_regular_file`)."""
    path = Path(path)
    raw = _read_regular_file(path, MAX_CONFIG_BYTES)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not UTF-8 text (byte {exc.start})") from None


def read_urdf_bytes(path: str | Path) -> bytes:
    """Read a URDF file: a regular file of at most MAX_URDF_BYTES; refusals name
    ``arm.urdf``."""
    return _read_regular_file(Path(path), MAX_URDF_BYTES, "arm.urdf")


class _ArmOnly(BaseModel):
    """The [arm] table alone, validated before its URDF is read (messages keep the key
    paths of :class:`Config`)."""

    model_config = ConfigDict(extra="ignore", frozen=True)
    arm: Arm


def _with_urdf_chain(data: Any, folder: Path | None) -> Any:
    """``data`` with its URDF read: for ``arm.model = "urdf"``, the file of ``arm.urdf``
    (relative to ``folder``, else to the working directory) is reduced to ``arm.chain``, the
    path made absolute, ``kinematics`` set to the chain's and, without a ``workspace``
    table, Ω set to the box of the URDF's joint limits. Other configurations pass
    unchanged."""
    arm = data.get("arm") if isinstance(data, dict) else None
    if not (isinstance(arm, dict) and arm.get("model") == "urdf"):
        return data
    from .urdf import planar_chain  # the URDF reader (lxml, yourdfpy) loads only for URDFs

    if "chain" in arm:
        raise ConfigError("is derived from arm.urdf when the file is read; remove it",
                          "arm.chain")
    if "kinematics" in data:
        raise ConfigError("not allowed with arm.model = \"urdf\": the URDF gives the link "
                          "lengths and the joint angles; remove the [kinematics] table",
                          "kinematics")
    try:
        keys = _ArmOnly.model_validate(_tuples({"arm": arm})).arm
    except ValidationError as exc:
        raise _format_validation_error(exc) from None
    except _KeyedError as exc:
        raise ConfigError(exc.message, f"arm.{exc.path}") from None
    path = Path(keys.urdf).expanduser()
    path = ((folder or Path.cwd()) / path if not path.is_absolute() else path).resolve()
    chain = planar_chain(read_urdf_bytes(path), base_link=keys.base_link,
                         tip_link=keys.tip_link, tip_offset=keys.tip_offset or (0.0, 0.0, 0.0),
                         gravity=keys.gravity)
    out = dict(data)
    out["arm"] = {**arm, "urdf": str(path), "chain": chain.model_dump(mode="python")}
    out["kinematics"] = {"lengths": list(chain.lengths), "angles": "relative",
                         "convention": "standard"}
    if "workspace" not in data:
        if not chain.limited:
            joint = next(j for j, lo, hi in zip(chain.joints, chain.q_lower, chain.q_upper)
                         if lo is None or hi is None)
            raise ConfigError(f"required: joint {joint!r} of {path.name} has no limits (it is "
                              f"continuous, or its limits lie beyond {ANGLE}), so the URDF "
                              f"gives no box for Ω", "workspace")
        out["workspace"] = {"q_lower": list(chain.q_lower), "q_upper": list(chain.q_upper)}
    return out


def parse_config_text(text: str, name: str = "the configuration", *,
                      folder: str | Path | None = None) -> Config:
    """Parse TOML ``text`` (``name`` says where it came from in messages) and validate it.

    A relative ``arm.urdf`` is resolved against ``folder`` (the configuration file's folder;
    by default the working directory).
    Every failure of the TOML reader is a ConfigError: a syntax error, nesting deep enough
    to exhaust its recursion, an integer beyond Python's int-string conversion limit."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{name} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{name} nests lists or inline tables too deeply to read; a "
                          f"configuration needs at most 4 levels") from None
    except ValueError:
        raise ConfigError(f"{name} holds an integer too long to read (at most "
                          f"{sys.get_int_max_str_digits()} digits)") from None
    return parse_config(_with_urdf_chain(data, Path(folder) if folder is not None else None))


def load_config(path: str | Path) -> Config:
    """Read, parse and validate a TOML configuration file (and the URDF it names)."""
    return parse_config_text(read_config_text(path), Path(path).name,
                             folder=Path(path).parent)


def config_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
