"""The SymPy model against Pinocchio, an independent rigid-body library: at 100 random
(q, q̇), M(q) against its CRBA, g(q) against RNEA(q, 0, 0) and C(q, q̇)q̇ against
RNEA(q, q̇, 0) − g(q), to 1e-10 relative.

Pinocchio reads the URDF examples (and URDF variants with offsets, flipped axes, merged
fixed links and off-line centres of mass) itself; for the ``planar`` examples a URDF is
written here from the link parameters, in the URDF's relative joint angles (for absolute
angles q_rel = T q, so M = Tᵀ M_rel T, g = Tᵀ g_rel, C q̇ = Tᵀ (C q̇)_rel).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rnpid_verify.config import load_config, parse_config, parse_config_text
from rnpid_verify.derivations.model import build_model
from tests.conftest import EXAMPLES
from tests.foundation.test_urdf import URDF_DIR, joint, link, load_urdf, two_link

pin = pytest.importorskip("pinocchio", reason="Pinocchio is not installed (pip install pin, "
                                              "in the test extras)")

RELATIVE_TOLERANCE = 1e-10     # float64 rigid-body algorithms against exact-rational SymPy
SAMPLES = 100


def _planar_urdf(config) -> tuple[str, np.ndarray]:
    """A URDF of a ``planar`` config's arm in the x-y plane of the world, and T with
    q_urdf = T q. The paper's convention (θ from +y towards +x) turns about -z with the
    links along +y; the standard one about +z with the links along +x."""
    arm, kin, n = config.arm, config.kinematics, config.n
    along = (0.0, 1.0, 0.0) if kin.convention == "paper" else (1.0, 0.0, 0.0)
    axis = (0.0, 0.0, -1.0) if kin.convention == "paper" else (0.0, 0.0, 1.0)
    parts = [link("base")]
    for i in range(n):
        parent = "base" if i == 0 else f"l{i}"
        offset = [0.0, 0.0, 0.0] if i == 0 else [kin.lengths[i - 1] * a for a in along]
        parts.append(joint(f"j{i + 1}", parent, f"l{i + 1}", "continuous", xyz=offset,
                           axis=axis))
        izz = arm.inertias[i]
        parts.append(link(f"l{i + 1}", arm.masses[i], [arm.com[i] * a for a in along],
                          inertia=(izz, 0.0, 0.0, izz, 0.0, izz)))
    T = np.eye(n) if kin.angles == "relative" else np.eye(n) - np.eye(n, k=-1)
    return f'<robot name="planar">{"".join(parts)}</robot>', T


def _pin_model(xml: str, gravity) -> object:
    model = pin.buildModelFromXML(xml)
    model.gravity.linear = np.asarray(gravity, float)
    return model


def _pin_q(model, names, q) -> np.ndarray:
    """Pinocchio's configuration vector for joint positions q of the named joints (a
    continuous joint is (cos, sin))."""
    out = pin.neutral(model)
    for name, value in zip(names, q):
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 2:
            out[jm.idx_q:jm.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            out[jm.idx_q] = value
    return out


def _pin_v(model, names, v) -> np.ndarray:
    out = np.zeros(model.nv)
    for name, value in zip(names, v):
        out[model.joints[model.getJointId(name)].idx_v] = value
    return out


def _pin_order(model, names, vec) -> np.ndarray:
    """A velocity-space vector of Pinocchio in the order of ``names``."""
    return np.array([vec[model.joints[model.getJointId(n)].idx_v] for n in names])


def assert_matches_pinocchio(config, xml: str, names, gravity, T=None, seed: int = 0):
    sym = build_model(config)
    model = _pin_model(xml, gravity)
    data = model.createData()
    n = config.n
    T = np.eye(n) if T is None else T
    idx = [model.joints[model.getJointId(nm)].idx_v for nm in names]
    rng = np.random.default_rng(seed)
    errors = {"M": [], "g": [], "Cqd": []}
    scales = {"M": 0.0, "g": 0.0, "Cqd": 0.0}
    for _ in range(SAMPLES):
        q, qd = rng.uniform(-math.pi, math.pi, n), rng.uniform(-2.0, 2.0, n)
        qp, vp = _pin_q(model, names, T @ q), _pin_v(model, names, T @ qd)
        M = pin.crba(model, data, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T                   # CRBA fills the upper triangle
        M = T.T @ M[np.ix_(idx, idx)] @ T
        g = T.T @ _pin_order(model, names, pin.rnea(model, data, qp, np.zeros(model.nv),
                                                    np.zeros(model.nv)))
        h = T.T @ _pin_order(model, names, pin.rnea(model, data, qp, vp, np.zeros(model.nv)))
        ours = {"M": np.asarray(sym.numpy("M")(*q), float),
                "g": np.asarray(sym.numpy("g")(*q), float).ravel(),
                "Cqd": np.asarray(sym.numpy("C")(*q, *qd), float) @ qd}
        theirs = {"M": M, "g": g, "Cqd": h - g}
        for key in errors:
            errors[key].append(np.max(np.abs(ours[key] - theirs[key])))
            scales[key] = max(scales[key], np.max(np.abs(theirs[key])))
    for key in errors:
        worst = max(errors[key])
        assert worst <= RELATIVE_TOLERANCE * max(scales[key], 1e-300), (key, worst, scales[key])


# The URDF examples and variants, read by Pinocchio itself -------------------------------

def _section4(base_link: str | None):
    text = ('[arm]\nmodel = "urdf"\nurdf = "paper_section4.urdf"\n'
            + (f'base_link = "{base_link}"\n' if base_link else "")
            + "gravity = [0.0, 0.0, -9.8]\n"
            + "[estimate]\nlengths = [0.9, 0.7]\n[task]\nx_d = [0.9, 1.2]\nq0 = [0.3, -0.3]\n"
            "[workspace]\nq_lower = [0.2, -1.5]\nq_upper = [1.6, -0.1]\n"
            '[controller]\nlaw = "rnpid"\nK_p = 3.0\nK_v = 30.0\nK_I = 1.0\nalpha = 2.0\n'
            "tau_max = 85.0\n[controller.s]\nrho = 20.0\neps = 0.5\n"
            "[controller.s_I]\nrho = 3.0\neps = 5.0\n")
    return parse_config_text(text, folder=URDF_DIR)


def _three_link():
    from tests.foundation.test_urdf import _three_link as build

    return build()


EXAMPLE_URDFS = [
    pytest.param(lambda: load_config(EXAMPLES / "pelican.toml"), id="pelican"),
    pytest.param(lambda: _section4("base"), id="section4-base"),
    pytest.param(lambda: _section4(None), id="section4-world"),
    pytest.param(_three_link, id="three-link", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("make", EXAMPLE_URDFS)
def test_urdf_examples_match_pinocchio(make):
    config = make()
    xml = Path(config.arm.urdf).read_text(encoding="utf-8")
    assert_matches_pinocchio(config, xml, config.arm.chain.joints, config.arm.gravity)


VARIANTS = {
    # joints off the link lines and out of the plane, centres of mass off the links
    "offsets": two_link(j1=joint("shoulder", "base", "l1", "continuous", xyz=(0.1, -0.2, 0.3),
                                 axis=(0, -1, 0)),
                        j2=joint("elbow", "l1", "l2", xyz=(0.45, 0.12, -0.05),
                                 axis=(0, -1, 0)),
                        l1=link("l1", 1.0, (0.25, 0.04, -0.03), 0.02,
                                inertia=(0.003, 0.0004, 0.0002, 0.02, 0.0001, 0.018)),
                        l2=link("l2", 0.6, (0.2, 0.03, 0.1), 0.01, rpy=(0.3, 0.2, 0.1),
                                inertia=(0.002, 0.0003, 0.0001, 0.01, 0.0002, 0.009)),
                        jt=joint("tool", "l2", "tip", "fixed", xyz=(0.35, -0.1, 0.02))),
    # a flipped joint frame, an opposite axis and a frame turned about the axis
    "flipped": two_link(j1=joint("shoulder", "base", "l1", axis=(0, 0, -1)),
                        j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), rpy=(math.pi, 0, 0.4),
                                 axis=(0, 0, -1))),
    # fixed children with their own inertials, on the chain and off it
    "merged": two_link(
        l1=link("l1", 1.0, (0.25, 0, 0), 0.02)
        + joint("motor_mount", "l1", "motor", "fixed", xyz=(0.5, 0, 0), rpy=(0.2, 0, 0.7))
        + link("motor", 0.5, (0, 0.1, 0.02), 0.001),
        l2=link("l2", 0.6, (0.2, 0, 0), 0.01)
        + joint("camera_mount", "l2", "camera", "fixed", xyz=(0.1, 0.05, 0.3))
        + link("camera", 0.2, (0.01, 0.0, 0.0), 0.0005)),
    # the axes tilted in the base frame, gravity at an angle to the plane
    "tilted": two_link(j1=joint("shoulder", "base", "l1", rpy=(0.0, math.pi / 2, math.pi / 4))),
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_urdf_variants_match_pinocchio(tmp_path, name):
    gravity = [1.0, -2.0, -9.0]
    arm = {"gravity": gravity} | ({"tip_link": "tip"} if name == "merged" else {})
    config = load_urdf(tmp_path, VARIANTS[name], **arm)
    assert_matches_pinocchio(config, VARIANTS[name], config.arm.chain.joints, gravity)


# The planar examples, as URDFs written from their link parameters ----------------------

def _planar_examples():
    for path in sorted(EXAMPLES.glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        if data.get("arm", {}).get("model") == "planar":
            n = len(data["kinematics"]["lengths"])
            yield pytest.param(path.name, id=path.stem,
                               marks=[pytest.mark.slow] if n == 3 else [])


@pytest.mark.parametrize("name", list(_planar_examples()))
def test_planar_examples_match_pinocchio(name):
    config = parse_config(tomllib.loads((EXAMPLES / name).read_text(encoding="utf-8")))
    xml, T = _planar_urdf(config)
    names = [f"j{i + 1}" for i in range(config.n)]
    assert_matches_pinocchio(config, xml, names, [*config.arm.gravity, 0.0], T)
