"""The configuration schema: one validated, frozen description of an arm, its estimate,
the task, the workspace Ω, the controller and the run settings.

``load_config(path)`` is the only function that opens a file; ``parse_config(mapping)`` is
pure and is what tests call. Every error is a :class:`~rnpid_verify.errors.ConfigError`
whose message starts with the key path (``controller.K_p: ...``). Units are SI: metres,
radians, seconds, newton-metres, kilograms.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import ConfigError

__all__ = [
    "Config", "load_config", "parse_config", "config_sha256", "MAX_CONFIG_BYTES",
    "Kinematics", "Estimate", "Arm", "Task", "Workspace", "Shaping", "Controller",
    "Verification", "Simulation", "LuGre", "Disturbance", "Noise", "Maps", "Report",
]

MAX_CONFIG_BYTES = 1_000_000  # a hand-written arm description is a few kB
MAX_JOINTS = 6

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vector = tuple[Finite, ...]
PositiveVector = tuple[Positive, ...]
GainSpec = Positive | tuple[Positive, ...] | tuple[tuple[Finite, ...], ...]
Formula = str


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Kinematics(_Section):
    """True kinematics of the planar arm; the task position x is measured with these.

    ``convention = "paper"`` is Section 4's: x = Σ l_i sin θ_i, y = Σ l_i cos θ_i (θ from the
    +y axis towards +x); ``"standard"``: x = Σ l_i cos θ_i, y = Σ l_i sin θ_i. θ_i = q_i for
    absolute angles, θ_i = q_1 + ... + q_i for relative ones. The task coordinates are (x) for
    one link, (x, y) for two, (x, y, θ_n) for three.
    """

    lengths: PositiveVector                          # l_i [m]
    angles: Literal["absolute", "relative"] = "absolute"
    convention: Literal["paper", "standard"] = "paper"


class Estimate(_Section):
    """The controller's kinematic model, which gives Ĵ(q) (Fig. 3)."""

    lengths: PositiveVector                          # l̂_i [m], Fig. 3(a)
    orientation_offset_deg: Finite = 0.0             # Δθ [deg], task-frame rotation, Fig. 3(b)
    jacobian_printed: tuple[tuple[Formula, ...], ...] | None = None  # a printed Ĵ(q) to check
    jacobian_source: Literal["derived", "printed"] = "derived"  # the Ĵ the controller uses
    p: Positive | Literal["derive"] = "derive"       # bound (32) on ‖J − Ĵ‖ over Ω

    @model_validator(mode="after")
    def _printed_present(self):
        if self.jacobian_source == "printed" and self.jacobian_printed is None:
            raise _keyed("jacobian_source", "\"printed\" needs estimate.jacobian_printed")
        return self


class Arm(_Section):
    """Dynamics (3): either physical link parameters, or M(q) and g(q) as formulas in q1..qn.

    With ``model = "matrices"`` the formulas may use q1..qn (and dq1..dqn in ``C_printed``).
    C(q, q̇) is always recomputed from the Christoffel symbols of M; a printed C is checked
    against it and, with ``C_source = "printed"``, used instead.
    """

    model: Literal["planar", "matrices"]
    masses: PositiveVector | None = None             # m_i [kg]
    com: tuple[NonNegative, ...] | None = None       # centre of mass along link i [m]
    inertias: tuple[NonNegative, ...] | None = None  # I_i about the centre of mass [kg m^2]
    gravity: tuple[Finite, Finite] = (0.0, 9.8)      # gravity acceleration, task frame [m/s^2]
    M: tuple[tuple[Formula, ...], ...] | None = None
    g: tuple[Formula, ...] | None = None
    C_printed: tuple[tuple[Formula, ...], ...] | None = None
    C_source: Literal["christoffel", "printed"] = "christoffel"

    @model_validator(mode="after")
    def _parts_present(self):
        if self.model == "planar":
            for key in ("masses", "com", "inertias"):
                if getattr(self, key) is None:
                    raise _keyed(key, "required when arm.model = \"planar\"")
            for key in ("M", "g"):
                if getattr(self, key) is not None:
                    raise _keyed(key, "only allowed when arm.model = \"matrices\"")
        else:
            for key in ("M", "g"):
                if getattr(self, key) is None:
                    raise _keyed(key, "required when arm.model = \"matrices\"")
            for key in ("masses", "com", "inertias"):
                if getattr(self, key) is not None:
                    raise _keyed(key, "only allowed when arm.model = \"planar\"")
        if self.C_source == "printed" and self.C_printed is None:
            raise _keyed("C_source", "\"printed\" needs arm.C_printed")
        return self


class Task(_Section):
    """Set point x_d and initial state: joint angles q0, or a task position x0 plus the
    inverse-kinematics branch (the sign of the elbow angle θ_2 − θ_1 for two links)."""

    x_d: Vector                                      # desired posture x_d [m]
    q0: Vector | None = None                         # q(0) [rad]
    x0: Vector | None = None                         # x(0) [m]
    ik_branch: Literal["positive", "negative"] | None = None
    qd0: Vector | None = None                        # q̇(0) [rad/s], default 0
    w0: Vector | None = None                         # w(0) of (21), default 0

    @model_validator(mode="after")
    def _one_initial_state(self):
        if (self.q0 is None) == (self.x0 is None):
            raise _keyed("q0", "give exactly one of task.q0 and task.x0")
        if self.x0 is not None and self.ik_branch is None:
            raise _keyed("ik_branch", "required with task.x0 (\"positive\" or \"negative\")")
        return self


class HalfSpace(_Section):
    """The half-space a·q ≥ b of joint space."""

    a: Vector
    b: Finite


class Workspace(_Section):
    """Ω (Assumption 1): the points q of the box [q_lower, q_upper] [rad] that satisfy every
    linear constraint a·q ≥ b and, when ``singularity_margin`` m > 0, |det J(q)| ≥ m and
    |det Ĵ(q)| ≥ m. With m = 0 the tool must prove J and Ĵ nonsingular on all of Ω."""

    q_lower: Vector
    q_upper: Vector
    constraints: tuple[HalfSpace, ...] = ()
    singularity_margin: NonNegative = 0.0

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
    rho: PositiveVector | Positive                   # ρ_i
    eps: tuple[Annotated[float, Field(gt=0)], ...] | Annotated[float, Field(gt=0)]  # ε_i
    m: PositiveVector | Positive | None = None       # m_i

    @field_validator("eps")
    @classmethod
    def _no_nan(cls, v):
        for x in (v if isinstance(v, tuple) else (v,)):
            if math.isnan(x):
                raise ValueError("must be a number, got nan")
        return v


class GravityEstimate(_Section):
    """ĝ(q) of (51): the model's g(q) times a scale (1 = exact compensation)."""

    scale: NonNegative = 1.0


class Controller(_Section):
    """The control law and its parameters.

    ``law``: ``rnpid`` (20)/(21); ``rnpid_simplified`` (46); ``rnpid_gravity`` (51);
    ``npid_unbounded`` (Sch.-B: ε_I = ∞); ``npid_back_calculation`` and
    ``npid_conditional_integration`` (classical anti-windup on the same NPID).
    """

    law: Literal["rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded",
                 "npid_back_calculation", "npid_conditional_integration"] = "rnpid"
    K_p: GainSpec
    K_v: GainSpec
    K_I: GainSpec
    alpha: Positive                                  # α
    s: Shaping                                       # s(·), (22)
    s_I: Shaping                                     # s_I(·), (23); ε_I may be inf
    tau_max: PositiveVector | Positive               # τ̄_i [N m], (17)
    gravity_estimate: GravityEstimate = GravityEstimate()
    back_calculation_gain: Positive = 5.0            # K_t [1/s] of back-calculation

    @model_validator(mode="after")
    def _s_finite(self):
        eps = self.s.eps if isinstance(self.s.eps, tuple) else (self.s.eps,)
        if any(math.isinf(e) for e in eps):
            raise _keyed("s.eps", "must be finite (only s_I.eps may be inf)")
        return self


class Verification(_Section):
    """Settings of the certificate (issue: verification engine)."""

    relative_tolerance: Positive = 1e-3   # target gap (upper - lower) / |upper| per constant
    box_budget: Annotated[int, Field(gt=0)] = 20000
    multistart: Annotated[int, Field(gt=0)] = 64
    delta: PositiveVector | Positive = 1.0           # δ of (52)/(53) [N m]
    disturbance_bound: tuple[NonNegative, ...] | NonNegative = 0.0  # |τ_d,i| of (47)-(49) [N m]
    T_s_set: Literal["decoupled", "coupled"] = "decoupled"
    kv_term_33: Literal["printed", "alpha"] = "printed"  # K_v term of (33)/(37): as printed or α·
    mu_bar_form: Literal["norm", "componentwise"] = "norm"
    k_j_form: Literal["transpose", "printed"] = "transpose"
    actuator_margin_form: Literal["worst_case", "printed"] = "worst_case"


class LuGre(_Section):
    """LuGre friction per joint, Section 4 (56)."""

    sigma0: Positive = 1e5          # σ0 [N m / rad]
    sigma1: Positive = math.sqrt(1e5)  # σ1 [N m s / rad]
    sigma2: NonNegative = 0.4       # σ2 [N m s / rad]
    f_c: Positive = 4.0             # Coulomb level [N m]
    f_s: Positive = 6.0             # stiction level [N m]
    v_s: Positive = 0.001           # Stribeck velocity [rad/s]


class Disturbance(_Section):
    """τ_d(t) of Section 4: random on joint 1, square wave plus chirp on joint 2.

    The paper gives no chirp parameters; these defaults (1 N m, 0.1 to 2 Hz over 20 s) are the
    project's choice.
    """

    random_std: tuple[NonNegative, ...] = (1.0, 0.0)        # [N m], variance 1 (N m)^2
    square_amplitude: tuple[NonNegative, ...] = (0.0, 1.0)  # [N m]
    square_frequency: Positive = 0.5                        # [Hz]
    chirp_amplitude: tuple[NonNegative, ...] = (0.0, 1.0)   # [N m]
    chirp_f0: Positive = 0.1                                # [Hz]
    chirp_f1: Positive = 2.0                                # [Hz]
    chirp_duration: Positive = 20.0                         # [s]
    sample_rate: Positive = 1000.0                          # [Hz] of the random signal


class Noise(_Section):
    """Zero-mean Gaussian measurement noise on the measured signals (standard deviations)."""

    q_std: NonNegative = 1e-4       # [rad]
    qd_std: NonNegative = 1e-3      # [rad/s]
    x_std: NonNegative = 1e-4       # [m]
    sample_rate: Positive = 1000.0  # [Hz]


class Campaign(_Section):
    """A Monte-Carlo campaign of the configured law (0 runs: none)."""

    runs: Annotated[int, Field(ge=0, le=100_000)] = 0
    length_error: NonNegative = 0.05        # relative std of each estimated length l̂_i
    orientation_std_deg: NonNegative = 2.0  # std of the task-frame offset Δθ [deg]
    q0_spread: NonNegative = 0.05           # each q_i(0) shifted by U(−spread, spread) [rad]
    scenario: Literal["nominal", "perturbed"] = "perturbed"


class Simulation(_Section):
    t_final: Positive = 20.0                 # [s]
    dt_output: Positive = 0.001              # output grid [s]
    schemes: tuple[Literal["rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded",
                           "npid_back_calculation", "npid_conditional_integration"], ...] = (
        "rnpid_simplified", "npid_unbounded", "npid_back_calculation",
        "npid_conditional_integration")
    scenarios: tuple[Literal["nominal", "perturbed"], ...] = ("nominal", "perturbed")
    seed: Annotated[int, Field(ge=0)] = 0
    rtol: Positive = 1e-8
    atol: Positive = 1e-10
    lugre: LuGre = LuGre()
    disturbance: Disturbance = Disturbance()
    noise: Noise = Noise()
    campaign: Campaign = Campaign()


class Maps(_Section):
    enabled: bool = True
    resolution: Annotated[int, Field(ge=2, le=2000)] = 100
    # Axis ranges; None: derived from the certificate's constants, centred on the design
    # (see rnpid_verify.design.maps.map_ranges).
    K_p_range: tuple[Positive, Positive] | None = None
    K_v_range: tuple[Positive, Positive] | None = None
    K_I_range: tuple[Positive, Positive] | None = None
    eps_I_range: tuple[Positive, Positive] | None = None

    @model_validator(mode="after")
    def _ordered_ranges(self):
        for key in ("K_p_range", "K_v_range", "K_I_range", "eps_I_range"):
            r = getattr(self, key)
            if r is not None and not r[0] < r[1]:
                raise _keyed(key, f"the lower end ({r[0]}) must be below the upper ({r[1]})")
        return self


class Report(_Section):
    title: str | None = None
    html: bool = True
    pdf: bool = True


class Config(_Section):
    """The whole configuration. ``n`` is the number of joints."""

    name: Annotated[str, Field(max_length=200)] = "rnpid-verify run"
    description: Annotated[str, Field(max_length=5000)] = ""
    kinematics: Kinematics
    estimate: Estimate
    arm: Arm
    task: Task
    workspace: Workspace
    controller: Controller
    verify: Verification = Verification()
    simulation: Simulation = Simulation()
    maps: Maps = Maps()
    report: Report = Report()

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
        mat = np.asarray(value, dtype=float)
        if mat.shape != (n, n):
            raise ConfigError(f"matrix must be {n}x{n}, got shape {mat.shape}", path)
        if not np.allclose(mat, mat.T, rtol=0, atol=0):
            raise ConfigError("matrix must be symmetric", path)
    else:
        mat = np.diag(per_axis(value, n, path))
    eig = np.linalg.eigvalsh(mat)
    if eig.min() <= 0:
        raise ConfigError(f"matrix must be positive definite, got eigenvalue {eig.min():.6g}",
                          path)
    return mat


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
        field = getattr(cls, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        cls = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if cls is None:
            return []
    return list(getattr(cls, "model_fields", {}))


def _format_validation_error(exc: ValidationError) -> ConfigError:
    errors = exc.errors(include_url=False)
    # A misspelt key shows up twice (unknown + missing): report the spelling first.
    err = sorted(errors, key=lambda e: e["type"] != "extra_forbidden")[0]
    loc = tuple(err["loc"])
    # Drop union-branch labels that pydantic inserts into locations.
    loc = tuple(p for p in loc if not (isinstance(p, str) and ("[" in p or p in
                                       ("tuple", "float", "str", "int", "bool"))))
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
    if kind == "extra_forbidden":
        key = str(loc[-1])
        close = difflib.get_close_matches(key, _fields_at(loc), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return ConfigError(f"unknown key {key!r}{hint}", path)
    if kind == "missing":
        return ConfigError("required key is missing", path)
    if kind == "finite_number":
        return ConfigError("must be a finite number (got nan or inf)", path)
    msg = err["msg"]
    if "input" in err and kind not in ("missing",):
        shown = repr(err["input"])
        msg = f"{msg} (got {shown[:80]})"
    return ConfigError(msg, path)


def parse_config(data: dict) -> Config:
    """Validate a mapping (as read from TOML) into a :class:`Config`."""
    if not isinstance(data, dict):
        raise ConfigError("the configuration must be a table of sections")
    try:
        return Config.model_validate(_tuples(data))
    except ValidationError as exc:
        raise _format_validation_error(exc) from None
    except _KeyedError as exc:
        raise ConfigError(exc.message, exc.path) from None


def _tuples(obj):
    """TOML arrays become tuples so that the frozen models hold immutable values."""
    if isinstance(obj, dict):
        return {k: _tuples(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return tuple(_tuples(v) for v in obj)
    return obj


def read_config_text(path: str | Path) -> str:
    """Read a config file as UTF-8 text with a size cap."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror}") from None
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path} is {size} bytes; the limit is {MAX_CONFIG_BYTES}")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror}") from None


def load_config(path: str | Path) -> Config:
    """Read, parse and validate a TOML configuration file."""
    text = read_config_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{Path(path).name} is not valid TOML: {exc}") from None
    return parse_config(data)


def config_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
