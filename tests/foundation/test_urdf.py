"""URDF input (issue 14): a serial chain of revolute joints with parallel axes becomes the
planar arm of the ``planar`` model; every refusal is a ConfigError naming the element.

The kinematics of each URDF below are checked against an independent forward kinematics
that multiplies the URDF's own homogeneous transforms (origin, then the rotation about the
joint axis); the dynamics against the planar config of the same parameters, the printed M
of Section 4 and the Pelican's M(q), g(q) of Kelly, Santibáñez & Loría (2005), Ch. 5.
Pinocchio's cross-check of M, g and C is in ``test_pinocchio.py``.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from rnpid_verify.config import (
    MAX_URDF_BYTES,
    load_config,
    parse_config,
    parse_config_text,
    read_config_text,
)
from rnpid_verify.derivations.model import build_model
from rnpid_verify.errors import ConfigError
from rnpid_verify.interpretations import interpretations
from tests.conftest import EXAMPLES, load_example_dict

URDF_DIR = EXAMPLES / "urdf"


# A small URDF writer -----------------------------------------------------------------------

def link(name: str, mass: float | None = None, com=(0.0, 0.0, 0.0), izz: float = 0.0,
         rpy=(0.0, 0.0, 0.0), inertia=None, extra: str = "") -> str:
    """A <link>; with ``mass`` an <inertial> at ``com`` (rotated by ``rpy``) whose inertia is
    ``inertia`` (ixx, ixy, ixz, iyy, iyz, izz) or diag(izz/10, izz, izz)."""
    body = extra
    if mass is not None:
        i = inertia or (izz / 10, 0.0, 0.0, izz, 0.0, izz)
        body += (f'<inertial><origin xyz="{_v(com)}" rpy="{_v(rpy)}"/><mass value="{mass}"/>'
                 f'<inertia ixx="{i[0]}" ixy="{i[1]}" ixz="{i[2]}" iyy="{i[3]}" '
                 f'iyz="{i[4]}" izz="{i[5]}"/></inertial>')
    return f'<link name="{name}">{body}</link>'


def joint(name: str, parent: str, child: str, kind: str = "revolute", xyz=(0.0, 0.0, 0.0),
          rpy=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), limit=(-2.0, 2.0)) -> str:
    lim = (f'<limit lower="{limit[0]}" upper="{limit[1]}" effort="10" velocity="1"/>'
           if kind in ("revolute", "prismatic") and limit else "")
    ax = f'<axis xyz="{_v(axis)}"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>{ax}{lim}'
            f'</joint>')


def robot(*parts: str, name: str = "test_arm") -> str:
    return f'<?xml version="1.0"?><robot name="{name}">{"".join(parts)}</robot>'


def _v(x) -> str:
    return " ".join(repr(float(v)) for v in x)


def two_link(**changes) -> str:
    """A two-link arm about z along x: l = (0.5, 0.4), m = (1, 0.6), lc = (0.25, 0.2),
    I = (0.02, 0.01); ``changes`` replace its parts by name."""
    parts = {
        "base": link("base"),
        "j1": joint("shoulder", "base", "l1"),
        "l1": link("l1", 1.0, (0.25, 0, 0), 0.02),
        "j2": joint("elbow", "l1", "l2", xyz=(0.5, 0, 0)),
        "l2": link("l2", 0.6, (0.2, 0, 0), 0.01),
        "jt": joint("tool", "l2", "tip", "fixed", xyz=(0.4, 0, 0)),
        "tip": link("tip"),
    }
    parts.update(changes)
    return robot(*(p for p in parts.values() if p))


def urdf_config_text(path: str, workspace: bool = True, **arm) -> str:
    """TOML of a two-link URDF config (``arm`` adds keys to [arm])."""
    lines = ["[arm]", 'model = "urdf"', f"urdf = {path!r}".replace("'", '"')]
    lines += [f"{k} = {_toml(v)}" for k, v in arm.items()]
    lines += ["[estimate]", "lengths = [0.51, 0.39]", "[task]", "x_d = [0.6, 0.3]",
              "q0 = [0.3, 0.6]"]
    if workspace:
        lines += ["[workspace]", "q_lower = [0.0, 0.3]", "q_upper = [0.6, 0.9]"]
    lines += ["[controller]", 'law = "rnpid"', "K_p = 100.0", "K_v = 30.0", "K_I = 10.0",
              "alpha = 0.05", "tau_max = 40.0", "[controller.s]", "rho = 10.0", "eps = 0.3",
              "[controller.s_I]", "rho = 1.0", "eps = 2.0"]
    return "\n".join(lines) + "\n"


def _toml(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def load_urdf(tmp_path: Path, text: str, workspace: bool = True, **arm):
    (tmp_path / "arm.urdf").write_text(text, encoding="utf-8")
    cfg = tmp_path / "arm.toml"
    cfg.write_text(urdf_config_text("arm.urdf", workspace, **arm), encoding="utf-8")
    return load_config(cfg)


# An independent forward kinematics from the URDF's transforms ---------------------------

def _rpy(r, p, y) -> np.ndarray:
    cr, sr, cp, sp_, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                               math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
                     [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
                     [-sp_, cp * sr, cp * cr]])


def _about(axis, angle) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _pose(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def urdf_tip(text: str, base: str, tip: str, q, tip_offset=(0, 0, 0)) -> np.ndarray:
    """The tip point in the base frame at joint positions q (movable joints in order),
    from the URDF's <origin> and <axis> elements alone."""
    from lxml import etree

    root = etree.fromstring(text.encode())
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain, name = [], tip
    while name != base:
        j = by_child[name]
        chain.append(j)
        name = j.find("parent").get("link")
    T, k = np.eye(4), 0
    for j in reversed(chain):
        o = j.find("origin")
        xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
        T = T @ _pose(_rpy(*rpy), xyz)
        if j.get("type") != "fixed":
            axis = [float(v) for v in j.find("axis").get("xyz").split()]
            T = T @ _pose(_about(axis, q[k]), np.zeros(3))
            k += 1
    return (T @ np.append(np.asarray(tip_offset, float), 1.0))[:3]


def assert_kinematics_match(config, text: str, samples: int = 100, seed: int = 0) -> None:
    """x(q) of the model equals the URDF's tip in (u, v) from joint 1's origin."""
    model = build_model(config)
    chain = config.arm.chain
    u, v, origin = (np.asarray(getattr(chain, k)) for k in ("u", "v", "origin"))
    offset = config.arm.tip_offset or (0, 0, 0)
    rng = np.random.default_rng(seed)
    for q in rng.uniform(-math.pi, math.pi, (samples, config.n)):
        p = urdf_tip(text, chain.base_link, chain.tip_link, q, offset) - origin
        expected = [u @ p, v @ p]
        np.testing.assert_allclose(model.forward(q)[:2], expected, rtol=0, atol=1e-12)


# Reduction: what a URDF becomes --------------------------------------------------------

def test_two_link_urdf_reduces_to_its_link_parameters(tmp_path):
    text = two_link()
    config = load_urdf(tmp_path, text)
    chain = config.arm.chain
    assert chain.joints == ("shoulder", "elbow") and chain.tip_link == "tip"
    assert chain.lengths == (0.5, 0.4) and config.kinematics.lengths == (0.5, 0.4)
    assert (config.kinematics.angles, config.kinematics.convention) == ("relative", "standard")
    assert chain.masses == (1.0, 0.6) and chain.com == (0.25, 0.2)
    assert chain.inertias == (0.02, 0.01) and chain.com_lateral == (0.0, 0.0)
    assert chain.angle_offsets == (0.0, 0.0) and chain.joint_signs == (1, 1)
    assert chain.gravity == (0.0, 0.0)             # along the axes: a horizontal arm
    assert_kinematics_match(config, text)


def test_fixed_joints_are_merged_with_the_parallel_axis_term(tmp_path):
    # link 1 carries a motor (a fixed child with its own inertial) at 0.5 m; link 2 a camera
    # on a side branch, so the tip must be named.
    text = two_link(
        l1=link("l1", 1.0, (0.25, 0, 0), 0.02) + joint("motor_mount", "l1", "motor", "fixed",
                                                      xyz=(0.5, 0, 0))
        + link("motor", 0.5, (0, 0.1, 0), 0.001),
        l2=link("l2", 0.6, (0.2, 0, 0), 0.01) + joint("camera_mount", "l2", "camera", "fixed",
                                                     xyz=(0.1, 0.05, 0.3))
        + link("camera", 0.2, (0.0, 0.0, 0.0), 0.0005))
    with pytest.raises(ConfigError, match=r"^arm.tip_link: the URDF branches at link 'l1'"):
        load_urdf(tmp_path, text)
    chain = load_urdf(tmp_path, text, tip_link="tip").arm.chain
    # body 1: 1 kg at (0.25, 0) and 0.5 kg at (0.5, 0.1)
    m1, c1 = 1.5, np.array([1.0 * 0.25 + 0.5 * 0.5, 0.5 * 0.1]) / 1.5
    I1 = 0.02 + 1.0 * np.sum((np.array([0.25, 0]) - c1) ** 2) \
        + 0.001 + 0.5 * np.sum((np.array([0.5, 0.1]) - c1) ** 2)
    # body 2 (from joint 2): 0.6 kg at (0.2, 0) and 0.2 kg at (0.1, 0.05); z is off-plane
    m2, c2 = 0.8, np.array([0.6 * 0.2 + 0.2 * 0.1, 0.2 * 0.05]) / 0.8
    I2 = 0.01 + 0.6 * np.sum((np.array([0.2, 0]) - c2) ** 2) \
        + 0.0005 + 0.2 * np.sum((np.array([0.1, 0.05]) - c2) ** 2)
    np.testing.assert_allclose(chain.masses, [m1, m2], rtol=1e-12)
    np.testing.assert_allclose(chain.com, [c1[0], c2[0]], rtol=1e-11)
    np.testing.assert_allclose(chain.com_lateral, [c1[1], c2[1]], rtol=1e-11)
    np.testing.assert_allclose(chain.inertias, [I1, I2], rtol=1e-11)


@pytest.mark.parametrize("variant", ["rpy_about_axis", "flipped_axis", "offset_origins",
                                     "tilted_plane"])
def test_joint_offsets_and_rotations_give_the_urdfs_kinematics(tmp_path, variant):
    if variant == "rpy_about_axis":
        # joint 2's frame turned by 60° about the axis, link 2 along its own y
        text = two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), rpy=(0, 0, math.pi / 3)),
                        l2=link("l2", 0.6, (0, 0.2, 0), 0.01),
                        jt=joint("tool", "l2", "tip", "fixed", xyz=(0, 0.4, 0)))
    elif variant == "flipped_axis":
        # joint 1 about -z (the plane's v is -y); joint 2's frame upside down (π about x)
        # with axis +z, which is -z in link 1: the same sense as joint 1
        text = two_link(j1=joint("shoulder", "base", "l1", axis=(0, 0, -1)),
                        j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), rpy=(math.pi, 0, 0),
                                 axis=(0, 0, 1)))
    elif variant == "offset_origins":
        # joints off the link lines, out of the plane, and the tip off the last link
        text = two_link(j1=joint("shoulder", "base", "l1", xyz=(0.1, -0.2, 0.3)),
                        j2=joint("elbow", "l1", "l2", xyz=(0.45, 0.12, -0.05)),
                        l2=link("l2", 0.6, (0.2, 0.03, 0.1), 0.01),
                        jt=joint("tool", "l2", "tip", "fixed", xyz=(0.35, -0.1, 0.02)))
    else:
        # every frame turned so that the axes are along (1, 1, 0)/√2 in the base
        tilt = (0.0, math.pi / 2, math.pi / 4)
        text = two_link(j1=joint("shoulder", "base", "l1", rpy=tilt))
    config = load_urdf(tmp_path, text)
    assert_kinematics_match(config, text)
    chain = config.arm.chain
    if variant == "rpy_about_axis":
        np.testing.assert_allclose(chain.angle_offsets, [0.0, math.pi / 2 + math.pi / 3])
        assert chain.lengths == (0.5, 0.4)
    if variant == "flipped_axis":
        assert chain.joint_signs == (1, 1) and chain.v == (0.0, -1.0, 0.0)
    if variant == "tilted_plane":
        np.testing.assert_allclose(chain.axis, [math.sqrt(0.5), math.sqrt(0.5), 0], atol=1e-15)


def test_an_opposite_axis_turns_its_joint_the_other_way(tmp_path):
    text = two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, 0, -1)))
    config = load_urdf(tmp_path, text)
    assert config.arm.chain.joint_signs == (1, -1)
    assert_kinematics_match(config, text)


def test_the_tip_offset_is_the_end_effector(tmp_path):
    text = two_link(jt="", tip="")
    with pytest.raises(ConfigError, match=r"^arm.tip_offset: the tip point .* lies on the axis "
                                          r"of joint 'elbow'"):
        load_urdf(tmp_path, text)
    config = load_urdf(tmp_path, text, tip_offset=[0.3, 0.4, 0.1])
    assert config.arm.chain.tip_link == "l2"
    assert config.arm.chain.lengths == (0.5, 0.5)
    np.testing.assert_allclose(config.arm.chain.angle_offsets, [0.0, math.atan2(0.4, 0.3)])
    assert_kinematics_match(config, text)


def test_continuous_joints_need_a_workspace(tmp_path):
    text = two_link(j1=joint("shoulder", "base", "l1", "continuous"),
                    j2=joint("elbow", "l1", "l2", "continuous", xyz=(0.5, 0, 0)))
    config = load_urdf(tmp_path, text)
    assert config.arm.chain.q_lower == (None, None)
    assert_kinematics_match(config, text)
    with pytest.raises(ConfigError, match=r"^workspace: required: joint 'shoulder' .* no "
                                          r"limits"):
        load_urdf(tmp_path, text, workspace=False)


def test_joint_limits_become_omega(tmp_path):
    text = two_link(j1=joint("shoulder", "base", "l1", limit=(0.1, 0.7)),
                    j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), limit=(0.2, 1.1)))
    config = load_urdf(tmp_path, text, workspace=False)
    assert config.workspace.q_lower == (0.1, 0.2) and config.workspace.q_upper == (0.7, 1.1)
    readings = {i.topic: i for i in interpretations(config)}
    omega = readings["Ω of the URDF arm"]
    assert "(0.1, 0.2)" in omega.choice and "(0.7, 1.1)" in omega.choice
    assert omega.config_key == "workspace"
    assert "URDF arm" in readings and "Task frame of the URDF arm" in readings
    # a workspace of the configuration's own is not said to come from the file
    given = load_urdf(tmp_path, text)
    assert "Ω of the URDF arm" not in {i.topic for i in interpretations(given)}


def test_gravity_is_taken_from_the_root_frame_into_the_plane(tmp_path):
    # the arm turns about world -y (a vertical x-z arm); gravity -z of the world
    text = two_link(j1=joint("shoulder", "base", "l1", axis=(0, -1, 0)),
                    j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, -1, 0)))
    chain = load_urdf(tmp_path, text).arm.chain
    assert (chain.u, chain.v, chain.gravity) == ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                                 (0.0, -9.81))
    chain = load_urdf(tmp_path, text, gravity=[0.0, 0.0, 9.8]).arm.chain
    assert chain.gravity == (0.0, 9.8)


# Where the file is found ----------------------------------------------------------------

def test_relative_paths_resolve_against_the_config_folder(tmp_path, monkeypatch):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text(two_link())
    cfg = tmp_path / "arm.toml"
    cfg.write_text(urdf_config_text("robots/arm.urdf"))
    monkeypatch.chdir("/")
    expected = str((tmp_path / "robots" / "arm.urdf").resolve())
    assert load_config(cfg).arm.urdf == expected
    # the CLI's and the API's path: read_config_text, then parse_config_text with the folder
    assert parse_config_text(read_config_text(cfg), cfg.name,
                             folder=cfg.parent).arm.urdf == expected
    # text without a folder: the working directory
    with pytest.raises(ConfigError, match=r"^arm.urdf: cannot read /robots/arm.urdf"):
        parse_config_text(read_config_text(cfg))
    # and the CLI run from another folder
    from rnpid_verify.cli import main

    assert main([str(cfg), "--out", str(tmp_path / "out"), "--quiet",
                 "--no-stability", "--no-sim", "--no-maps", "--no-audit", "--no-design",
                 "--no-report"]) in (0, 1)


def test_the_urdf_reader_loads_only_for_urdf_configs():
    import subprocess
    import sys

    code = ("import sys; from rnpid_verify.config import load_config; "
            f"load_config({str(EXAMPLES / 'certified_two_link.toml')!r}); "
            "print(sorted(m for m in ('yourdfpy', 'lxml', 'rnpid_verify.urdf') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_loaded_config_reparses_without_the_file(tmp_path):
    config = load_urdf(tmp_path, two_link())
    (tmp_path / "arm.urdf").unlink()
    again = parse_config(config.model_dump(mode="python"))   # as remedies and sweeps do
    assert again == config


def test_urdf_keys_belong_to_the_urdf_model(tmp_path):
    base = {**copy.deepcopy(load_example_dict("certified_two_link.toml"))}
    base["arm"]["tip_link"] = "tip"
    with pytest.raises(ConfigError, match=r'^arm.tip_link: only allowed when arm.model = '
                                          r'"urdf"'):
        parse_config(base)
    base["arm"].pop("tip_link")
    base["arm"]["gravity"] = [0.0, 0.0, -9.8]
    with pytest.raises(ConfigError, match=r"^arm.gravity: must be 2 numbers"):
        parse_config(base)
    text = urdf_config_text("arm.urdf") + "[kinematics]\nlengths = [0.5, 0.4]\n"
    (tmp_path / "arm.urdf").write_text(two_link())
    with pytest.raises(ConfigError, match=r"^kinematics: not allowed with arm.model = "
                                          r'"urdf"'):
        parse_config_text(text, folder=tmp_path)
    data = tomllib.loads(urdf_config_text("arm.urdf"))
    with pytest.raises(ConfigError, match=r"^arm.chain: required"):
        parse_config({**data, "kinematics": {"lengths": [0.5, 0.4]}})
    config = load_urdf(tmp_path, two_link())
    dumped = config.model_dump(mode="python")
    dumped["kinematics"]["lengths"] = (0.5, 0.41)
    with pytest.raises(ConfigError, match=r"^kinematics.lengths: must be \[0.5, 0.4\]"):
        parse_config(dumped)
    with pytest.raises(ConfigError, match=r"^arm.gravity: must be 3 numbers"):
        load_urdf(tmp_path, two_link(), gravity=[0.0, -9.8])


# Refusals: each names the element --------------------------------------------------------

BAD = [
    pytest.param(two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, 1, 0))),
                 {}, r"^arm.urdf: joint 'elbow': axis \(0, 1, 0\) is not parallel to "
                     r"\(0, 0, 1\)", id="axes-not-parallel"),
    pytest.param(two_link(j2=joint("elbow", "l1", "l2", "prismatic", xyz=(0.5, 0, 0))), {},
                 r"^arm.urdf: joint 'elbow' is prismatic", id="prismatic"),
    pytest.param(two_link(j1=joint("shoulder", "base", "l1", "floating")), {},
                 r"^arm.urdf: joint 'shoulder' is floating", id="floating"),
    pytest.param(two_link(j1=joint("shoulder", "base", "l1", "planar")), {},
                 r"^arm.urdf: joint 'shoulder' is planar", id="planar"),
    pytest.param(two_link(l2=link("l2", 0.6, (0.2, 0, 0), 0.01)
                          + joint("elbow2", "l1", "l3", xyz=(0.5, 0, 0)) + link("l3", 1.0)),
                 {}, r"^arm.tip_link: the URDF branches at link 'l1' \(joints 'elbow', "
                     r"'elbow2'\); give arm.tip_link", id="branching"),
    pytest.param(two_link(l2=link("l2", 0.6, (0.2, 0, 0), 0.01)
                          + joint("elbow2", "l1", "l3", xyz=(0.5, 0, 0)) + link("l3", 1.0)),
                 {"tip_link": "tip"}, r"^arm.urdf: joint 'elbow2' \(revolute\) moves link "
                                      r"'l3', which hangs off the chain", id="moving-branch"),
    pytest.param(two_link(l2=link("l2")), {}, r"^arm.urdf: link 'l2' \(moved by joint "
                                             r"'elbow'\) has no <inertial>",
                 id="missing-inertial"),
    pytest.param(two_link(l2=link("l2", extra='<visual><geometry><mesh filename="package://'
                                             'arm/l2.stl"/></geometry></visual>')), {},
                 r"^arm.urdf: link 'l2' \(moved by joint 'elbow'\) has <mesh> "
                 r"'package://arm/l2.stl' but no <inertial>", id="mesh-only"),
    pytest.param(two_link().replace("</robot>", ""), {}, r"^arm.urdf: is not valid XML: ",
                 id="not-xml"),
    pytest.param('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]><robot name="r">'
                 '<link name="&a;"/></robot>', {}, r"^arm.urdf: holds a document type "
                                                   r"declaration", id="entities"),
    pytest.param('<?xml version="1.0"?><sdf version="1.6"/>', {},
                 r"^arm.urdf: is XML but not a URDF: its root element is <sdf>", id="sdf"),
    pytest.param(two_link(l1=link("l1", 1.0, (0.25, 0, 0), 0.02).replace(' izz="0.02"', "")),
                 {}, r"^arm.urdf: link 'l1': its <inertial> has no <inertia> izz",
                 id="inertia-incomplete"),
    pytest.param(two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0)).replace(
        'xyz="0.5 0.0 0.0"', 'xyz="0.5 0.0"')), {},
        r"^arm.urdf: joint 'elbow': <origin xyz=\"0.5 0.0\">: needs 3 finite numbers",
        id="origin-short"),
    pytest.param(two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), limit=None)), {},
                 r"^arm.urdf: joint 'elbow' is revolute but has no <limit", id="no-limit"),
    pytest.param(two_link(j2=joint("elbow", "l1", "l2", xyz=(0.0, 0, 0.3))), {},
                 r"^arm.urdf: joints 'shoulder' and 'elbow' lie on one axis",
                 id="coincident-axes"),
    pytest.param(two_link(), {"base_link": "bsae"}, r"^arm.base_link: no link 'bsae' in the "
                                                    r"URDF; did you mean 'base'\?",
                 id="unknown-base"),
    pytest.param(two_link(), {"tip_link": "tpi"}, r"^arm.tip_link: no link 'tpi' in the "
                                                  r"URDF; did you mean 'tip'\?",
                 id="unknown-tip"),
    pytest.param(two_link(), {"base_link": "l1"}, r"^arm.base_link: joint 'shoulder' "
                                                  r"between the root link 'base' and 'l1' is "
                                                  r"revolute", id="moving-base"),
    pytest.param(two_link(tip=link("tip") + joint("loop", "tip", "base", "fixed")), {},
                 r"^arm.urdf: has no root link", id="cycle"),
]


@pytest.mark.parametrize("text, arm, match", BAD)
def test_bad_urdf_is_refused_naming_the_element(tmp_path, text, arm, match):
    with pytest.raises(ConfigError, match=match):
        load_urdf(tmp_path, text, **arm)


def test_missing_large_and_irregular_files_are_refused(tmp_path):
    cfg = tmp_path / "arm.toml"
    cfg.write_text(urdf_config_text("missing.urdf"))
    with pytest.raises(ConfigError, match=r"^arm.urdf: cannot read .*missing.urdf: No such "
                                          r"file"):
        load_config(cfg)
    (tmp_path / "folder.urdf").mkdir()
    cfg.write_text(urdf_config_text("folder.urdf"))
    with pytest.raises(ConfigError, match=r"^arm.urdf: cannot read .*folder.urdf: it is a "
                                          r"directory, not a regular file"):
        load_config(cfg)
    big = two_link().replace("</robot>", "<!--" + "x" * MAX_URDF_BYTES + "--></robot>")
    with pytest.raises(ConfigError, match=rf"^arm.urdf: .*arm.urdf is {len(big)} bytes; the "
                                          rf"limit is {MAX_URDF_BYTES}"):
        load_urdf(tmp_path, big)
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "pipe.urdf")
        cfg.write_text(urdf_config_text("pipe.urdf"))
        with pytest.raises(ConfigError, match=r"a named pipe \(FIFO\), not a regular file"):
            load_config(cfg)


def test_cli_exits_2_on_a_bad_urdf_without_traceback(tmp_path, capsys):
    from rnpid_verify.cli import main

    (tmp_path / "arm.urdf").write_text(
        two_link(j2=joint("elbow", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, 1, 0))))
    cfg = tmp_path / "arm.toml"
    cfg.write_text(urdf_config_text("arm.urdf"))
    assert main([str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "arm.urdf: joint 'elbow': axis (0, 1, 0) is not parallel to (0, 0, 1)" in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


# The example URDFs against the planar model and the literature -------------------------

def _planar_twin(config, **arm) -> dict:
    """The ``planar`` config of a URDF config's link parameters (zero offsets)."""
    chain = config.arm.chain
    assert chain.angle_offsets == (0.0,) * config.n and chain.com_lateral == (0.0,) * config.n
    data = config.model_dump(mode="python")
    data["arm"] = {"model": "planar", "masses": chain.masses, "com": chain.com,
                   "inertias": chain.inertias, "gravity": chain.gravity, **arm}
    return data


def _section4(workspace: dict | None = None, **arm):
    """The Section 4 URDF measured from its base (x down), with Case 1's design in the
    URDF's relative angles: q(0) = (0.3, -0.3), x_d = (0.9, 1.2) in (down, across)."""
    text = "\n".join([
        "[arm]", 'model = "urdf"', 'urdf = "paper_section4.urdf"', 'base_link = "base"',
        "gravity = [0.0, 0.0, -9.8]", *[f"{k} = {_toml(v)}" for k, v in arm.items()],
        "[estimate]", "lengths = [0.9, 0.7]",
        "[task]", "x_d = [0.9, 1.2]", "q0 = [0.3, -0.3]",
        "[workspace]", "q_lower = [0.2, -1.5]", "q_upper = [1.6, -0.1]",
        "[controller]", 'law = "rnpid_simplified"', "K_p = 3.0", "K_v = 30.0", "K_I = 1.0",
        "alpha = 2.0", "tau_max = 85.0", "[controller.s]", "rho = 20.0", "eps = 0.5",
        "[controller.s_I]", "rho = 3.0", "eps = 5.0"])
    return parse_config_text(text, folder=URDF_DIR)


def _assert_same_model(a, b) -> None:
    for key in ("M", "g", "x", "J", "Jhat", "C"):
        diff = (getattr(a, key) - getattr(b, key)).applyfunc(sp.simplify)
        assert diff == sp.zeros(*diff.shape), key


def test_section4_urdf_is_the_planar_arm_of_the_same_parameters():
    config = _section4()
    chain = config.arm.chain
    assert (chain.lengths, chain.masses, chain.com, chain.inertias, chain.gravity) == (
        (0.8, 0.8), (4.0, 8.0), (0.4, 0.5), (0.64, 1.2), (9.8, 0.0))
    _assert_same_model(build_model(config), build_model(parse_config(_planar_twin(config))))


def test_section4_urdf_reproduces_the_printed_M_and_the_consistent_g(paper_case1):
    # Section 4 prints M = [[6.4, 3.2 cos(q2 − q1)], [3.2 cos(q2 − q1), 3.2]] and
    # g = [78.4 sin q1, 4 sin q2] in absolute angles; one planar arm gives g2 = 39.2 sin q2.
    model = build_model(_section4())
    printed = build_model(paper_case1)
    qa1, qa2 = printed.q
    r1, r2 = model.q
    to_relative = {r1: qa1, r2: qa2 - qa1}
    T = sp.Matrix([[1, 0], [-1, 1]])                 # q_relative = T q_absolute
    M_abs = (T.T * model.M.subs(to_relative) * T).applyfunc(sp.simplify)
    assert (M_abs - printed.M).applyfunc(sp.simplify) == sp.zeros(2, 2)
    g_abs = (T.T * model.g.subs(to_relative)).applyfunc(sp.simplify)
    assert sp.simplify(g_abs[0] - printed.g[0]) == 0
    assert sp.simplify(g_abs[1] - sp.Rational(392, 10) * sp.sin(qa2)) == 0


def test_section4_urdf_from_the_world_frame_is_the_same_arm_turned():
    # with the root as base the task frame is (world y, world z): the arm hangs at β = -π/2
    text = (URDF_DIR / "paper_section4.urdf").read_text()
    config = parse_config_text(
        urdf_config_text("paper_section4.urdf", gravity=[0.0, 0.0, -9.8]), folder=URDF_DIR)
    chain = config.arm.chain
    assert chain.angle_offsets == (-math.pi / 2, -math.pi / 2) and chain.gravity == (0, -9.8)
    assert_kinematics_match(config, text)
    np.testing.assert_allclose(chain.origin, [0, 0, 1.0])
    a, b = build_model(config), build_model(_section4())
    assert (a.M - b.M).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (a.g - b.g).applyfunc(sp.simplify) == sp.zeros(2, 1)


def _three_link():
    text = "\n".join([
        "[arm]", 'model = "urdf"', 'urdf = "three_link.urdf"',
        "[estimate]", "lengths = [0.408, 0.294, 0.204]",
        "[task]", "x_d = [0.52621837, 0.67538823, 1.4]", "q0 = [0.55, 0.25, 0.35]",
        "[controller]", 'law = "rnpid"', "K_p = 100.0", "K_v = 30.0", "K_I = 10.0",
        "alpha = 0.05", "tau_max = [40.0, 25.0, 10.0]", "[controller.s]", "rho = 10.0",
        "eps = 0.3", "[controller.s_I]", "rho = 1.0", "eps = 2.0"])
    return parse_config_text(text, folder=URDF_DIR)


def test_three_link_urdf_reduces_to_the_planar_three_link_parameters():
    config = _three_link()
    assert config.workspace.q_lower == (-1.5, -2.5, -2.5)      # the URDF's limits
    chain = config.arm.chain
    assert (chain.lengths, chain.masses, chain.com, chain.inertias, chain.gravity) == (
        (0.4, 0.3, 0.2), (1.2, 0.8, 0.4), (0.2, 0.15, 0.1), (0.016, 0.006, 0.0013),
        (0.0, -9.81))
    assert chain.angle_offsets == (0.0,) * 3 and chain.joint_signs == (1,) * 3


@pytest.mark.slow
def test_three_link_urdf_is_the_planar_three_link_arm():
    # two three-link derivations take about 11 s
    config = _three_link()
    model = build_model(config)
    twin = build_model(parse_config(_planar_twin(config)))
    for q in np.random.default_rng(3).uniform(-math.pi, math.pi, (100, 3)):
        for key in ("M", "g", "x", "J"):
            a, b = model.numpy(key)(*q), twin.numpy(key)(*q)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(),
                                       err_msg=key)
    assert_kinematics_match(config, (URDF_DIR / "three_link.urdf").read_text(), samples=20)
    np.testing.assert_allclose(model.forward([0.6, 0.4, 0.4]), [0.52621837, 0.67538823, 1.4],
                               atol=1e-8)


def test_pelican_model_is_kellys():
    # Kelly, Santibáñez & Loría (2005), Ch. 5 (the Pelican prototype), relative angles from
    # the downward vertical: M11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos q2) + I1 + I2,
    # M12 = m2 (lc2² + l1 lc2 cos q2) + I2, M22 = m2 lc2² + I2,
    # g1 = (m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2), g2 = m2 lc2 g sin(q1 + q2).
    config = load_config(EXAMPLES / "pelican.toml")
    model = build_model(config)
    l1, lc1, lc2 = (sp.Rational(s) for s in ("0.26", "0.0983", "0.0229"))
    m1, m2, I1, I2, g0 = (sp.Rational(s) for s in ("6.5225", "2.0458", "0.1213", "0.0116",
                                                   "9.81"))
    q1, q2 = model.q
    c2 = sp.cos(q2)
    M = sp.Matrix([[m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2,
                    m2 * (lc2**2 + l1 * lc2 * c2) + I2],
                   [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2]])
    g = sp.Matrix([(m1 * lc1 + m2 * l1) * g0 * sp.sin(q1) + m2 * lc2 * g0 * sp.sin(q1 + q2),
                   m2 * lc2 * g0 * sp.sin(q1 + q2)])
    assert (model.M - M).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (model.g - g).applyfunc(sp.simplify) == sp.zeros(2, 1)
    # Kelly's x = l1 sin q1 + l2 sin(q1 + q2), y = −l1 cos q1 − l2 cos(q1 + q2), y up
    x = sp.Matrix([l1 * sp.sin(q1) + l1 * sp.sin(q1 + q2),
                   -l1 * sp.cos(q1) - l1 * sp.cos(q1 + q2)])
    assert (model.x - x).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert config.vector(config.controller.tau_max).tolist() == [150.0, 15.0]


@pytest.mark.slow
def test_section4_urdf_certificate_equals_the_planar_ones():
    from rnpid_verify.derivations.checks import model_checks
    from rnpid_verify.verify.certify import verify

    results = []
    for config in (_section4(), parse_config(_planar_twin(_section4()))):
        model = build_model(config)
        ranges = list(zip(config.workspace.q_lower, config.workspace.q_upper))
        results.append(verify(config, model, model_checks(model, ranges)))
    a, b = results
    assert a.verdict == b.verdict
    assert a.constants.keys() == b.constants.keys() and a.constants
    for key, bound in a.constants.items():
        other = b.constants[key]
        for side in ("upper", "lower"):
            x, y = getattr(bound, side), getattr(other, side)
            assert (x is None) == (y is None), (key, side)
            if x is not None:
                assert abs(x - y) <= 1e-12 * max(abs(x), abs(y), 1e-300), (key, side, x, y)
    assert [c.status for c in a.conditions] == [c.status for c in b.conditions]
