"""Read a URDF robot description into the joint-by-joint data of a serial chain.

The file is parsed as data with the standard library's XML reader (no URDF parser on the
package index fits the project's dependency policy: ``urdf-parser-py`` is tied to ROS releases,
``yourdfpy`` and ``urchin`` bring mesh and scene libraries we do not need, and Pinocchio, the
test oracle, is a development dependency only).

What is honoured: ``revolute`` and ``continuous`` joints (origin ``xyz``/``rpy``, ``axis``,
``limit`` effort/velocity/lower/upper, ``dynamics`` damping/friction), ``fixed`` joints (merged:
their transforms are composed into the next moving joint's origin, and the inertials of the
links they attach are added to the moving link they hang from, or dropped when they hang from
the fixed base), and link ``inertial`` elements. Anything else that would change the dynamics is
refused with :class:`UrdfError`, never dropped: prismatic, floating and planar joints, branching
chains (two moving joints below one body), closed loops (a link with two parents), several
root links, and moving links without an ``inertial``. A fixed-attached link without one (a tool
frame such as ``tool0``) is a massless frame, as URDF defines it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["SerialChain", "UrdfError", "parse_urdf", "read_urdf", "rpy_from_matrix", "rpy_matrix"]

_MOVING = ("revolute", "continuous")
_REFUSED = {
    "prismatic": "a prismatic joint",
    "floating": "a floating joint (a free-flying base)",
    "planar": "a planar joint",
}


class UrdfError(ValueError):
    """A URDF the serial-arm plant cannot honour; the message names the element."""


@dataclass(frozen=True, eq=False)
class SerialChain:
    """The serial chain of a URDF after merging its fixed joints (n moving joints).

    Attributes
    ----------
    name : str
        The robot's name.
    joint_names : tuple of str
        The moving joints, base to tip.
    origin_xyz, origin_rpy : numpy.ndarray
        (n, 3): joint i's frame at q = 0 in the frame of joint i − 1 (the base for i = 0).
    axis : numpy.ndarray
        (n, 3) unit rotation axes in each joint's frame.
    mass : numpy.ndarray
        (n,) link masses, kg (fixed-attached links merged).
    com : numpy.ndarray
        (n, 3) centres of mass in each joint's frame, m.
    inertia : numpy.ndarray
        (n, 6) rotational inertia about the centre of mass in the joint's axes:
        ixx, ixy, ixz, iyy, iyz, izz (kg·m²).
    damping, friction : numpy.ndarray
        (n,) URDF ``dynamics``: viscous damping N·m·s/rad, Coulomb friction N·m.
    effort, velocity, lower, upper : numpy.ndarray
        (n,) URDF ``limit`` (effort N·m, velocity rad/s, position rad; ±inf for continuous).
    """

    name: str
    joint_names: tuple[str, ...]
    origin_xyz: np.ndarray
    origin_rpy: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    damping: np.ndarray
    friction: np.ndarray
    effort: np.ndarray
    velocity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def n(self) -> int:
        """Number of moving joints."""
        return len(self.joint_names)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a rotation matrix (the inverse of :func:`rpy_matrix`)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) > 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # pitch = ±π/2: only roll ∓ yaw is defined; take yaw = 0
        roll = math.atan2(-r[1, 2], r[1, 1])
        yaw = 0.0
    return np.array([roll, pitch, yaw])


# ------------------------------------------------------------------------------------ parsing


def _floats(element: ET.Element | None, attribute: str, default: str, where: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise UrdfError(f"{where}: {attribute}={text!r} is not a list of numbers") from None
    if not np.all(np.isfinite(values)):
        raise UrdfError(f"{where}: {attribute}={text!r} must be finite")
    return values


def _number(element: ET.Element | None, attribute: str, default: float, where: str) -> float:
    values = _floats(element, attribute, repr(default), where)
    if values.size != 1:
        raise UrdfError(f"{where}: {attribute} must be one number")
    return float(values[0])


def _transform(element: ET.Element | None, where: str) -> np.ndarray:
    """The 4×4 transform of an ``origin`` element (identity when absent)."""
    xyz = _floats(element, "xyz", "0 0 0", where + " origin")
    rpy = _floats(element, "rpy", "0 0 0", where + " origin")
    if xyz.size != 3 or rpy.size != 3:
        raise UrdfError(f"{where}: origin xyz and rpy need 3 numbers each")
    transform = np.eye(4)
    transform[:3, :3] = rpy_matrix(rpy)
    transform[:3, 3] = xyz
    return transform


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray  # in the link frame
    inertia: np.ndarray  # 3×3 about the com, in the link axes


def _inertial(link: ET.Element) -> _Inertial | None:
    where = f"link {link.get('name')!r}"
    element = link.find("inertial")
    if element is None:
        return None
    mass = _number(element.find("mass"), "value", math.nan, where + " mass")
    if not mass >= 0.0:
        raise UrdfError(f"{where}: inertial needs a <mass value> >= 0")
    origin = _transform(element.find("origin"), where + " inertial")
    tensor = element.find("inertia")
    if tensor is None:
        raise UrdfError(f"{where}: inertial has no <inertia>")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ixx, ixy, ixz, iyy, iyz, izz = (_number(tensor, k, 0.0, where + " inertia") for k in names)
    local = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    rotation = origin[:3, :3]
    return _Inertial(mass, origin[:3, 3].copy(), rotation @ local @ rotation.T)


@dataclass
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    element: ET.Element


def _joints(root: ET.Element, links: dict[str, ET.Element]) -> list[_Joint]:
    joints = []
    for element in root.findall("joint"):
        name = element.get("name", "?")
        kind = element.get("type", "")
        where = f"joint {name!r}"
        if kind in _REFUSED:
            raise UrdfError(
                f"{where} is {_REFUSED[kind]}: the serial-arm plant has revolute and continuous "
                "joints only (fix it in the URDF, as the shipped Panda fixes its fingers)"
            )
        if kind not in (*_MOVING, "fixed"):
            raise UrdfError(f"{where}: unknown joint type {kind!r}")
        parent, child = element.find("parent"), element.find("child")
        if parent is None or child is None:
            raise UrdfError(f"{where}: needs <parent link> and <child link>")
        for end in (parent.get("link"), child.get("link")):
            if end not in links:
                raise UrdfError(f"{where}: no link named {end!r}")
        origin = _transform(element.find("origin"), where)
        joints.append(_Joint(name, kind, parent.get("link"), child.get("link"), origin, element))
    return joints


def _moving_data(joint: _Joint) -> dict[str, float | np.ndarray]:
    where = f"joint {joint.name!r}"
    axis = _floats(joint.element.find("axis"), "xyz", "1 0 0", where + " axis")
    if axis.size != 3 or not np.linalg.norm(axis) > 0.0:
        raise UrdfError(f"{where}: axis must be 3 numbers, not all zero")
    limit = joint.element.find("limit")
    dynamics = joint.element.find("dynamics")
    if joint.kind == "revolute" and limit is None:
        raise UrdfError(f"{where}: a revolute joint needs <limit> (URDF)")
    unbounded = joint.kind == "continuous"
    return {
        "axis": axis / np.linalg.norm(axis),
        "effort": _number(limit, "effort", math.inf, where + " limit"),
        "velocity": _number(limit, "velocity", math.inf, where + " limit"),
        "lower": -math.inf if unbounded else _number(limit, "lower", 0.0, where + " limit"),
        "upper": math.inf if unbounded else _number(limit, "upper", 0.0, where + " limit"),
        "damping": _number(dynamics, "damping", 0.0, where + " dynamics"),
        "friction": _number(dynamics, "friction", 0.0, where + " dynamics"),
    }


def read_urdf(path: str | Path) -> SerialChain:
    """Read a URDF file into a :class:`SerialChain` (see :func:`parse_urdf`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise UrdfError(f"{path}: cannot read: {error}") from None
    return parse_urdf(text)


def parse_urdf(text: str) -> SerialChain:
    """Parse the text of a URDF into a :class:`SerialChain`.

    Raises
    ------
    UrdfError
        One line naming the element, for anything the plant cannot honour (module docstring).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise UrdfError(f"not readable XML: {error}") from None
    if root.tag != "robot":
        raise UrdfError(f"the root element is <{root.tag}>, not <robot>")
    links = {link.get("name", "?"): link for link in root.findall("link")}
    joints = _joints(root, links)
    parents: dict[str, _Joint] = {}
    for joint in joints:
        if joint.child in parents:
            raise UrdfError(
                f"link {joint.child!r} has two parent joints ({parents[joint.child].name!r}, "
                f"{joint.name!r}): a closed loop"
            )
        parents[joint.child] = joint
    roots = [name for name in links if name not in parents]
    if len(roots) != 1:
        raise UrdfError(f"expected one root link, found {len(roots)}: {roots}")
    children: dict[str, list[_Joint]] = {name: [] for name in links}
    for joint in joints:
        children[joint.parent].append(joint)
    return _chain(root.get("name", "robot"), roots[0], links, children)


def _chain(
    name: str, root: str, links: dict[str, ET.Element], children: dict[str, list[_Joint]]
) -> SerialChain:
    bodies: list[dict] = []  # one per moving joint
    # (link, transform of the link in the current body's frame, body index or -1 for the base)
    stack: list[tuple[str, np.ndarray, int]] = [(root, np.eye(4), -1)]
    moving_below: dict[int, str] = {}
    while stack:
        link, transform, body = stack.pop()
        inertial = _inertial(links[link])
        if body >= 0 and inertial is not None:
            rotation = transform[:3, :3]
            bodies[body]["parts"].append(
                (
                    inertial.mass,
                    transform[:3, :3] @ inertial.com + transform[:3, 3],
                    rotation @ inertial.inertia @ rotation.T,
                )
            )
        for joint in children[link]:
            placed = transform @ joint.origin
            if joint.kind == "fixed":
                stack.append((joint.child, placed, body))
                continue
            if body in moving_below:
                raise UrdfError(
                    f"joints {moving_below[body]!r} and {joint.name!r} both move below one body: "
                    "a branching chain (the plant is a serial chain)"
                )
            moving_below[body] = joint.name
            if links[joint.child].find("inertial") is None:
                raise UrdfError(f"link {joint.child!r} (moved by {joint.name!r}) has no <inertial>")
            bodies.append(
                {"joint": joint.name, "placed": placed, "parts": [], **_moving_data(joint)}
            )
            stack.append((joint.child, np.eye(4), len(bodies) - 1))
    if not bodies:
        raise UrdfError("no revolute or continuous joint: nothing moves")
    merged = [_merge(body["parts"]) for body in bodies]

    def column(key: str) -> np.ndarray:
        return np.array([body[key] for body in bodies], dtype=float)

    return SerialChain(
        name=name,
        joint_names=tuple(body["joint"] for body in bodies),
        origin_xyz=np.array([body["placed"][:3, 3] for body in bodies]),
        origin_rpy=np.array([rpy_from_matrix(body["placed"][:3, :3]) for body in bodies]),
        axis=np.array([body["axis"] for body in bodies]),
        mass=np.array([m for m, _, _ in merged]),
        com=np.array([c for _, c, _ in merged]),
        inertia=np.array([i[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]] for _, _, i in merged]),
        damping=column("damping"),
        friction=column("friction"),
        effort=column("effort"),
        velocity=column("velocity"),
        lower=column("lower"),
        upper=column("upper"),
    )


def _merge(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """One rigid body from parts (mass, centre, inertia about the centre), in one frame."""
    mass = sum(m for m, _, _ in parts)
    if mass == 0.0:
        return 0.0, np.zeros(3), sum((i for _, _, i in parts), np.zeros((3, 3)))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        d = c - com
        inertia += i + m * (float(d @ d) * np.eye(3) - np.outer(d, d))  # parallel axes
    return mass, com, inertia
