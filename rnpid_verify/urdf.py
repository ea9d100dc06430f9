"""A planar arm from a URDF file: a serial chain of revolute joints with parallel axes,
reduced to the link parameters of the planar model (:mod:`.derivations.mechanics`).

The file is parsed by yourdfpy (without meshes and without a scene graph) after lxml has
checked that it is well-formed XML without a document type declaration (so no entity is
ever expanded) and that its elements have the attributes yourdfpy reads. This module, with
lxml and yourdfpy, is imported only when a configuration names a URDF. The chain runs from
``base_link`` (default: the root link) to ``tip_link`` (default: the single leaf below the
base); fixed joints on it are merged, and links that hang off it by fixed joints move with
the link they hang from.

Everything is computed at q = 0 in the frame of the base link. With a the unit axis of the
first joint, the plane of motion is spanned by u, the base's x axis projected onto the plane
(its y axis when a is along x), and v = a × u, so that a positive joint angle turns the arm
from u towards v. Every point p of the arm is taken to (u·(p − o), v·(p − o)), o being the
first joint's origin. Link i is the segment from joint i to joint i + 1 (the last ends at
the tip point): its length l_i, its direction β_i at q = 0, and θ_i = β_i + Σ_{k≤i} s_k q_k
with s_k = ±1 the orientation of joint k's axis against a. Body i — every link that joint i
moves and joint i + 1 does not — has its mass, its centre of mass along and across segment
i, and its moment of inertia about the axis through its centre of mass: a·I·a for each
<inertial> rotated into the base frame, plus the parallel-axis term of each to the body's
centre of mass. Gravity, given in the root link's frame, is rotated into the base frame and
projected onto (u, v); its component along the axes exerts no torque about them.

Numbers are tidied once: a derived length, mass, inertia or gravity component within 1e-12
of 0 is 0, and the rest keep 12 significant digits, so that the decimals of the file reach
SymPy as the decimals they were (0.26, not 0.26000000000000006 from a rotation by π/2).
"""

from __future__ import annotations

import difflib
import hashlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import yourdfpy
from lxml import etree
from pydantic import ValidationError

from .config import (
    ANGLE,
    COM_OFFSET,
    GRAVITY,
    INERTIA,
    LENGTH,
    MASS,
    MAX_NAME_CHARS,
    Interval,
    UrdfChain,
)
from .errors import ConfigError

__all__ = ["planar_chain", "PARALLEL_TOLERANCE", "MIN_SEGMENT_LENGTH", "TIDY_ZERO",
           "TIDY_DIGITS", "MAX_JOINTS"]

# |a_i × a_1| of unit axes: 1e-9 rad of misalignment is far below any machining tolerance
# and far above the rounding of a chain of rpy rotations (about 1e-15).
PARALLEL_TOLERANCE = 1e-9
# A segment shorter than this (1 nm) puts two joints, or the tip and its joint, on one axis.
MIN_SEGMENT_LENGTH = 1e-9
# Derived numbers within this of 0 are 0: cos(π/2) = 6e-17 is rounding, not geometry.
TIDY_ZERO = 1e-12
# Significant digits kept of a derived number: beyond any URDF's precision, and few enough
# that 0.26 from a rotated frame is 0.26 again.
TIDY_DIGITS = 12
MAX_JOINTS = 3                     # the planar model's 1 to 3 links

_MOVING = ("revolute", "continuous")
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
# Numeric attributes of URDF elements: tag -> {attribute: how many numbers}
_NUMBERS = {"origin": {"xyz": 3, "rpy": 3}, "axis": {"xyz": 3}, "mass": {"value": 1},
            "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
            "inertia": dict.fromkeys(_INERTIA_KEYS, 1), "box": {"size": 3},
            "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
            "mesh": {"scale": 3}, "color": {"rgba": 4}}
# The shapes of <geometry> and the attributes each needs (meshes are named, never read)
_GEOMETRY = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",),
             "mesh": ("filename",)}


def _refuse(message: str, key: str = "arm.urdf") -> ConfigError:
    return ConfigError(message, key)


def _vec(v: Sequence[float]) -> str:
    """(0, 1, 0) or (0.7071, 0, -0.7071)."""
    return "(" + ", ".join(f"{float(x) + 0.0:.4g}" for x in v) + ")"


def _tidy(x: float) -> float:
    return 0.0 if abs(x) < TIDY_ZERO else float(f"{x:.{TIDY_DIGITS}g}")


def _suggest(name: str, names: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else f"; its links are {_listed(names)}"


def _listed(names: Sequence[str], limit: int = 8) -> str:
    shown = ", ".join(repr(n) for n in list(names)[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


# The XML, checked before yourdfpy sees it ------------------------------------------------

def _well_formed(data: bytes):
    """The root element of ``data``, refused unless it is well-formed XML without a
    document type declaration (no DTD is loaded and no entity expanded)."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False, remove_comments=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise _refuse(f"is not valid XML: {exc}") from None
    if root.getroottree().docinfo.doctype:
        raise _refuse("holds a document type declaration (<!DOCTYPE ...>); a URDF needs "
                      "none, and its entities are not expanded here")
    if root.tag != "robot":
        raise _refuse(f"is XML but not a URDF: its root element is <{root.tag}>, not "
                      f"<robot>")
    if not root.get("name"):
        raise _refuse("its <robot> element has no name")
    return root


def _owner(element) -> str:
    """``link 'a'``, ``joint 'b'`` or ``<robot>``: where an element sits, for messages."""
    node = element
    while node is not None:
        if node.tag in ("link", "joint") and node.getparent() is not None \
                and node.getparent().tag == "robot":
            return f"{node.tag} {node.get('name')!r}"
        node = node.getparent()
    return "<robot>"


def _check_elements(root) -> None:
    """Names present and unique, joint types known, parent and child named, and every
    numeric attribute a list of finite numbers of the right length."""
    for tag in ("link", "joint"):
        seen: set[str] = set()
        for el in root.findall(tag):
            name = el.get("name")
            if not name:
                raise _refuse(f"a <{tag}> has no name")
            if len(name) > MAX_NAME_CHARS:
                raise _refuse(f"a <{tag}> name has {len(name)} characters; at most "
                              f"{MAX_NAME_CHARS} are allowed")
            if name in seen:
                raise _refuse(f"two <{tag}> elements are named {name!r}")
            seen.add(name)
    for el in root.findall("joint"):
        where = _owner(el)
        kind = el.get("type")
        if kind not in _JOINT_TYPES:
            raise _refuse(f"{where}: type {kind!r} is not a URDF joint type "
                          f"({', '.join(_JOINT_TYPES)})")
        for part in ("parent", "child"):
            sub = el.find(part)
            if sub is None or not sub.get("link"):
                raise _refuse(f"{where}: no <{part} link=\"...\"/>")
    for el in root.iter("visual", "collision"):
        geometry = el.find("geometry")
        shape = geometry[0] if geometry is not None and len(geometry) else None
        if shape is None or shape.tag not in _GEOMETRY:
            raise _refuse(f"{_owner(el)}: a <{el.tag}> needs a <geometry> holding a <box>, "
                          f"<cylinder>, <sphere> or <mesh>")
        missing = [a for a in _GEOMETRY[shape.tag] if shape.get(a) is None]
        if missing:
            raise _refuse(f"{_owner(el)}: <{shape.tag}> has no {', '.join(missing)}")
    for el in root.iter(*_NUMBERS):
        for attr, count in _NUMBERS[el.tag].items():
            text = el.get(attr)
            if text is None:
                continue
            try:
                values = [float(t) for t in text.split()]
            except ValueError:
                values = []
            if len(values) != count or not all(math.isfinite(v) for v in values):
                what = "a finite number" if count == 1 else f"{count} finite numbers"
                raise _refuse(f"{_owner(el)}: <{el.tag} {attr}=\"{text[:40]}\">: needs "
                              f"{what}")
    for el in root.findall("link"):
        inertial = el.find("inertial")
        if inertial is None:
            continue
        where = _owner(el)
        mass = inertial.find("mass")
        if mass is None or mass.get("value") is None:
            raise _refuse(f"{where}: its <inertial> has no <mass value=\"...\"/>")
        inertia = inertial.find("inertia")
        missing = [k for k in _INERTIA_KEYS if inertia is None or inertia.get(k) is None]
        if missing:
            raise _refuse(f"{where}: its <inertial> has no <inertia> "
                          + ("element" if inertia is None else f"{', '.join(missing)}"))


def _load(data: bytes):
    """The yourdfpy robot of checked URDF bytes (no meshes, no scene graph)."""
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False,
                                  load_meshes=False, build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - the checks above passed: the file is at fault
        raise _refuse(f"yourdfpy cannot read it ({type(exc).__name__}: {exc})") from None
    return urdf.robot


# The tree --------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Tree:
    links: dict            # name -> yourdfpy Link
    parent_joint: dict     # link name -> the joint whose child it is
    child_joints: dict     # link name -> joints whose parent it is
    root: str

    def path_up(self, link: str, stop: str | None = None) -> list:
        """The joints from ``link`` up to ``stop`` (or the root), nearest first."""
        joints = []
        while link != stop and link in self.parent_joint:
            joint = self.parent_joint[link]
            joints.append(joint)
            link = joint.parent
        return joints

    def subtree(self, link: str) -> list[str]:
        out, todo = [], [link]
        while todo:
            name = todo.pop()
            out.append(name)
            todo.extend(j.child for j in self.child_joints.get(name, ()))
        return out


def _tree(robot) -> _Tree:
    links = {link.name: link for link in robot.links}
    parent_joint: dict = {}
    child_joints: dict = {name: [] for name in links}
    for joint in robot.joints:
        for part, name in (("parent", joint.parent), ("child", joint.child)):
            if name not in links:
                raise _refuse(f"joint {joint.name!r}: its {part} link {name!r} is not a <link> "
                              f"of the URDF")
        if joint.child in parent_joint:
            raise _refuse(f"link {joint.child!r} is the child of two joints, "
                          f"{parent_joint[joint.child].name!r} and {joint.name!r}; a URDF is "
                          f"a tree")
        parent_joint[joint.child] = joint
        child_joints[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if not links:
        raise _refuse("has no <link>")
    if len(roots) != 1:
        raise _refuse(f"has {len(roots)} root links ({_listed(roots)}); a URDF is one tree "
                      f"with one root" if roots else "has no root link: its joints form a "
                                                     "cycle")
    tree = _Tree(links, parent_joint, child_joints, roots[0])
    reached = tree.subtree(tree.root)
    if len(reached) != len(links):
        lost = sorted(set(links) - set(reached))
        raise _refuse(f"links {_listed(lost)} are not below the root link {tree.root!r}: "
                      f"their joints form a cycle")
    return tree


def _chain_ends(tree: _Tree, base_link: str | None, tip_link: str | None) -> tuple[str, str]:
    base = base_link if base_link is not None else tree.root
    if base not in tree.links:
        raise _refuse(f"no link {base!r} in the URDF{_suggest(base, list(tree.links))}",
                      "arm.base_link")
    for joint in tree.path_up(base):
        if joint.type != "fixed":
            raise _refuse(f"joint {joint.name!r} between the root link {tree.root!r} and "
                          f"{base!r} is {joint.type}; the base of the arm must be fixed to "
                          f"the world", "arm.base_link")
    if tip_link is None:
        tip = base
        while tree.child_joints[tip]:
            below = tree.child_joints[tip]
            if len(below) > 1:
                raise _refuse(f"the URDF branches at link {tip!r} (joints "
                              f"{_listed([j.name for j in below])}); give arm.tip_link, the "
                              f"link that carries the end effector", "arm.tip_link")
            tip = below[0].child
        return base, tip
    if tip_link not in tree.links:
        raise _refuse(f"no link {tip_link!r} in the URDF{_suggest(tip_link, list(tree.links))}",
                      "arm.tip_link")
    if tip_link == base or base not in [j.parent for j in tree.path_up(tip_link)]:
        raise _refuse(f"link {tip_link!r} is not below arm.base_link {base!r}", "arm.tip_link")
    return base, tip_link


def _transform(origin) -> np.ndarray:
    return np.eye(4) if origin is None else np.asarray(origin, dtype=float)


def _frames(tree: _Tree, base: str) -> dict[str, np.ndarray]:
    """The pose of every link below ``base`` in its frame at q = 0 (4x4)."""
    frames = {base: np.eye(4)}
    todo = [base]
    while todo:
        name = todo.pop()
        for joint in tree.child_joints[name]:
            frames[joint.child] = frames[name] @ _transform(joint.origin)
            todo.append(joint.child)
    return frames


def _root_rotation(tree: _Tree, base: str) -> np.ndarray:
    """The rotation of the base link's frame in the root link's."""
    R = np.eye(3)
    for joint in tree.path_up(base):              # nearest first: compose outward
        R = _transform(joint.origin)[:3, :3] @ R
    return R


# The reduction ---------------------------------------------------------------------------

def _plane(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u: the base x axis projected onto the plane ⟂ axis (y when the axis is along x);
    v = axis × u."""
    ex, ey = np.eye(3)[0], np.eye(3)[1]
    first = ex if abs(axis @ ex) < 1 - PARALLEL_TOLERANCE else ey
    u = first - (first @ axis) * axis
    u = _unit(u / np.linalg.norm(u))
    return u, _unit(np.cross(axis, u))


def _unit(a: np.ndarray) -> np.ndarray:
    """A unit vector with its rounding tidied: entries within TIDY_ZERO of 0 or ±1 are."""
    a = np.where(np.abs(a) < TIDY_ZERO, 0.0, a)
    return np.clip(np.where(np.abs(np.abs(a) - 1) < TIDY_ZERO, np.sign(a), a), -1.0, 1.0)


def _moving_joints(tree: _Tree, base: str, tip: str) -> tuple[list, list]:
    """The joints from base to tip (base first) and the movable ones among them."""
    path = list(reversed(tree.path_up(tip, stop=base)))
    for joint in path:
        if joint.type not in (*_MOVING, "fixed"):
            raise _refuse(f"joint {joint.name!r} is {joint.type}; the arm must be a chain of "
                          f"revolute or continuous joints (fixed joints are merged)")
        if joint.type in _MOVING and joint.mimic is not None:
            raise _refuse(f"joint {joint.name!r} mimics joint {joint.mimic.joint!r}; every "
                          f"joint of the arm must move on its own")
    moving = [j for j in path if j.type in _MOVING]
    if not moving:
        raise _refuse(f"the chain from {base!r} to {tip!r} has no revolute or continuous "
                      f"joint")
    if len(moving) > MAX_JOINTS:
        raise _refuse(f"the chain from {base!r} to {tip!r} has {len(moving)} revolute joints "
                      f"({_listed([j.name for j in moving])}); arms of 1 to {MAX_JOINTS} "
                      f"joints are supported")
    return path, moving


def _bodies(tree: _Tree, path: list, moving: list, base: str, tip: str) -> dict[str, int]:
    """Which body (index of the moving joint) each link that moves belongs to; refused when
    a joint off the chain could move a link on its own."""
    on_path = {j.name for j in path}
    owner: dict[str, int] = {}
    index = {j.name: i for i, j in enumerate(moving)}
    todo = [(j.child, index[j.name]) for j in moving]
    while todo:
        name, body = todo.pop()
        owner[name] = body
        for joint in tree.child_joints[name]:
            if joint.name in index:
                continue
            if joint.name not in on_path and joint.type != "fixed":
                raise _refuse(f"joint {joint.name!r} ({joint.type}) moves link "
                              f"{joint.child!r}, which hangs off the chain from {base!r} to "
                              f"{tip!r}; only fixed joints may leave the chain")
            todo.append((joint.child, body))
    return owner


@dataclass(frozen=True)
class _Body:
    mass: float
    com: np.ndarray            # in the plane (u, v), relative to joint 1 [m]
    inertia: float             # about the axis through com [kg m^2]


def _body(tree: _Tree, names: list[str], frames, axis, project, joint_name: str) -> _Body:
    parts = []                 # (mass, planar centre of mass, a·I·a)
    for name in sorted(names):
        link = tree.links[name]
        inertial = link.inertial
        if inertial is None:
            if link.visuals or link.collisions:
                geometry = [g.geometry for g in (*link.visuals, *link.collisions)]
                mesh = next((g.mesh.filename for g in geometry if g.mesh is not None), None)
                what = f"<mesh> {mesh!r}" if mesh else "geometry"
                raise _refuse(f"link {name!r} (moved by joint {joint_name!r}) has {what} but "
                              f"no <inertial>; its mass and inertia are needed (meshes are "
                              f"not read)")
            continue
        mass = float(inertial.mass)
        if mass < 0:
            raise _refuse(f"link {name!r}: <mass value=\"{mass:g}\"> is negative")
        pose = frames[name] @ _transform(inertial.origin)
        I_local = np.asarray(inertial.inertia, dtype=float)
        principal = np.linalg.eigvalsh(I_local)
        if principal[0] < -TIDY_ZERO * max(1.0, abs(principal[-1])):
            raise _refuse(f"link {name!r}: its <inertia> is not positive semidefinite "
                          f"(principal moment {principal[0]:.6g})")
        I_base = pose[:3, :3] @ I_local @ pose[:3, :3].T
        parts.append((mass, project(pose[:3, 3]), float(axis @ I_base @ axis)))
    mass = sum(m for m, _, _ in parts)
    if mass <= 0:
        raise _refuse(f"link {names[0]!r} (moved by joint {joint_name!r}) has no <inertial> "
                      f"with a positive mass; every moving link needs one")
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(j + m * float((c - com) @ (c - com)) for m, c, j in parts)
    return _Body(mass, com, inertia)


def _in_range(value: float, interval: Interval, what: str) -> float:
    if value not in interval:
        raise _refuse(f"{what} is {value:.6g} {interval.unit}".rstrip()
                      + f"; it must lie in {interval}")
    return value


def planar_chain(data: bytes, *, base_link: str | None = None, tip_link: str | None = None,
                 tip_offset: Sequence[float] = (0.0, 0.0, 0.0),
                 gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> UrdfChain:
    """The planar arm a URDF describes.

    Parameters
    ----------
    data : bytes
        The URDF file's content.
    base_link, tip_link : str or None
        The ends of the chain; None: the root link, and the single leaf below the base.
    tip_offset : sequence of 3 float
        The end effector in the tip link's frame [m].
    gravity : sequence of 3 float
        The gravity acceleration in the root link's frame [m/s^2].

    Returns
    -------
    UrdfChain
        Link lengths, angle offsets and signs, inertial parameters, gravity in the plane,
        joint limits, and the plane's frame (see the module docstring).

    Raises
    ------
    ConfigError
        Naming ``arm.urdf`` (and the element), ``arm.base_link``, ``arm.tip_link`` or
        ``arm.tip_offset``: not well-formed XML, not a tree, a joint that is not revolute,
        continuous or fixed, axes that are not parallel, a moving link without
        <inertial>, two joints (or the tip and its joint) on one axis.
    """
    root = _well_formed(data)
    _check_elements(root)
    tree = _tree(_load(data))
    base, tip = _chain_ends(tree, base_link, tip_link)
    path, moving = _moving_joints(tree, base, tip)
    frames = _frames(tree, base)

    axes = []
    for joint in moving:
        local = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), float)
        if np.linalg.norm(local) < PARALLEL_TOLERANCE:
            raise _refuse(f"joint {joint.name!r}: axis {_vec(local)} has no direction")
        axes.append(frames[joint.child][:3, :3] @ (local / np.linalg.norm(local)))
    axis = _unit(axes[0])
    for joint, a in zip(moving[1:], axes[1:]):
        if np.linalg.norm(np.cross(a, axis)) > PARALLEL_TOLERANCE:
            raise _refuse(f"joint {joint.name!r}: axis {_vec(a)} is not parallel to "
                          f"{_vec(axis)}, the axis of joint {moving[0].name!r} (both in the "
                          f"frame of link {base!r}); the arm would not move in one plane")
    signs = [1 if a @ axis > 0 else -1 for a in axes]
    u, v = _plane(axis)
    origin = frames[moving[0].child][:3, 3]

    def project(p: np.ndarray) -> np.ndarray:
        return np.array([u @ (p - origin), v @ (p - origin)])

    tip_point = frames[tip] @ np.append(np.asarray(tip_offset, float), 1.0)
    points = [project(frames[j.child][:3, 3]) for j in moving] + [project(tip_point[:3])]
    lengths, offsets = [], []
    for i, joint in enumerate(moving):
        d = points[i + 1] - points[i]
        length = float(np.hypot(*d))
        if length < MIN_SEGMENT_LENGTH:
            if i + 1 < len(moving):
                raise _refuse(f"joints {joint.name!r} and {moving[i + 1].name!r} lie on one "
                              f"axis: link {joint.child!r} has no length in the plane of "
                              f"motion")
            raise _refuse(f"the tip point (the origin of link {tip!r} plus arm.tip_offset) "
                          f"lies on the axis of joint {joint.name!r}, so the last link has no "
                          f"length; give arm.tip_offset or a tip_link beyond the joint",
                          "arm.tip_offset")
        lengths.append(_in_range(_tidy(length), LENGTH, f"link {joint.child!r}'s length"))
        offsets.append(math.atan2(d[1], d[0]))

    owner = _bodies(tree, path, moving, base, tip)
    masses, along, across, inertias = [], [], [], []
    for i, joint in enumerate(moving):
        names = [name for name, body in owner.items() if body == i]
        names.sort(key=lambda n: n != joint.child)          # the joint's own link first
        body = _body(tree, names, frames, axis, project, joint.name)
        r = body.com - points[i]
        direction = np.array([math.cos(offsets[i]), math.sin(offsets[i])])
        normal = np.array([-direction[1], direction[0]])
        label = f"link {joint.child!r}"
        masses.append(_in_range(_tidy(body.mass), MASS, f"the mass of {label}"))
        along.append(_in_range(_tidy(float(r @ direction)), COM_OFFSET,
                               f"the centre of mass of {label} along it"))
        across.append(_in_range(_tidy(float(r @ normal)), COM_OFFSET,
                                f"the centre of mass of {label} across it"))
        inertias.append(_in_range(_tidy(body.inertia), INERTIA, f"the inertia of {label}"))

    g_base = _root_rotation(tree, base).T @ np.asarray(gravity, float)
    g_plane = [_tidy(float(u @ g_base)), _tidy(float(v @ g_base))]
    for x in g_plane:
        if x not in GRAVITY:
            raise _refuse(f"its component in the plane of motion is {x:.6g} m/s^2; it must "
                          f"lie in {GRAVITY}", "arm.gravity")

    lower, upper = [], []
    for joint in moving:
        limit = joint.limit
        lo = hi = None
        if joint.type == "revolute":
            if limit is None or limit.lower is None or limit.upper is None:
                raise _refuse(f"joint {joint.name!r} is revolute but has no <limit lower=... "
                              f"upper=...>; give the limits or make it continuous")
            lo, hi = float(limit.lower), float(limit.upper)
            if not lo < hi:
                raise _refuse(f"joint {joint.name!r}: <limit lower=\"{lo:g}\" "
                              f"upper=\"{hi:g}\">: lower must be below upper")
            if lo not in ANGLE or hi not in ANGLE:
                lo = hi = None          # wider than any Ω: as if continuous
        lower.append(lo)
        upper.append(hi)

    try:
        return UrdfChain.model_validate({
            "robot": root.get("name"), "sha256": hashlib.sha256(data).hexdigest(),
            "base_link": base, "tip_link": tip,
            "joints": tuple(j.name for j in moving), "links": tuple(j.child for j in moving),
            "axis": tuple(float(x) for x in axis), "u": tuple(float(x) for x in u),
            "v": tuple(float(x) for x in v),
            "origin": tuple(_tidy(float(x)) for x in origin),
            "lengths": tuple(lengths), "angle_offsets": tuple(offsets),
            "joint_signs": tuple(signs), "masses": tuple(masses), "com": tuple(along),
            "com_lateral": tuple(across), "inertias": tuple(inertias),
            "gravity": tuple(g_plane), "q_lower": tuple(lower), "q_upper": tuple(upper),
        }, context={"joints": len(moving)})
    except ValidationError as exc:   # a derived number outside the schema's ranges
        raise _refuse(f"reduces to a planar arm the schema refuses: {exc.errors()[0]['msg']}"
                      ) from None
