"""Python binding of the serial-arm dynamics in C (``csrc/serial_arm.c``).

The C code is the one implementation of the arm's rigid-body dynamics; this binding exposes it
to the tests (held against Pinocchio) and to design-time tools, on the data of a
:class:`~plant_models.urdf.SerialChain`::

    arm = SerialArm(read_urdf(ROBOTS / "ur5.urdf"))
    qdd = arm.forward_dynamics(q, qd, tau)
"""

from __future__ import annotations

import ctypes
import functools
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plant_models.build import compile_library
from plant_models.urdf import SerialChain

__all__ = ["MAX_JOINTS", "ROBOTS", "SerialArm", "SerialArmError"]

CSRC = Path(__file__).resolve().parent / "csrc"
#: The robot descriptions shipped with the project (mesh-free URDFs with their licences).
ROBOTS = Path(__file__).resolve().parent / "robots"
MAX_JOINTS = 32  # SERIAL_ARM_MAX_JOINTS
_P = ctypes.POINTER(ctypes.c_double)


class SerialArmError(ValueError):
    """The C code refused the parameters, or M(q) is not positive definite."""


class _Parameters(ctypes.Structure):
    _fields_ = (
        ("n", ctypes.c_size_t),
        ("origin_xyz", _P),
        ("origin_rpy", _P),
        ("axis", _P),
        ("mass", _P),
        ("com", _P),
        ("inertia", _P),
        ("damping", _P),
        ("friction", _P),
        ("friction_smoothing", ctypes.c_double),
        ("gravity", ctypes.c_double),
        ("payload_mass", ctypes.c_double),
        ("payload_com", _P),
    )


class _Model(ctypes.Structure):
    _fields_ = (
        ("n", ctypes.c_size_t),
        ("rotation", ctypes.c_double * 9 * MAX_JOINTS),
        ("position", ctypes.c_double * 3 * MAX_JOINTS),
        ("axis", ctypes.c_double * 3 * MAX_JOINTS),
        ("mass", ctypes.c_double * MAX_JOINTS),
        ("first_moment", ctypes.c_double * 3 * MAX_JOINTS),
        ("inertia", ctypes.c_double * 9 * MAX_JOINTS),
        ("damping", ctypes.c_double * MAX_JOINTS),
        ("friction", ctypes.c_double * MAX_JOINTS),
        ("friction_smoothing", ctypes.c_double),
        ("gravity", ctypes.c_double),
    )


@functools.cache
def _library() -> ctypes.CDLL:
    """``serial_arm.c`` compiled once per process into a temporary folder."""
    work = Path(tempfile.mkdtemp(prefix="neurofmu-serial-arm-"))
    for name in ("serial_arm.c", "serial_arm.h"):
        shutil.copy(CSRC / name, work / name)
    output = work / "libserial_arm.so"
    compile_library(work, output, ("-fvisibility=default", "serial_arm.c"))
    lib = ctypes.CDLL(str(output))
    model = ctypes.POINTER(_Model)
    prototypes = {
        "serial_arm_configure": (
            ctypes.c_int,
            [model, ctypes.POINTER(_Parameters), ctypes.c_char_p, ctypes.c_size_t],
        ),
        "serial_arm_inverse_dynamics": (None, [model, _P, _P, _P, ctypes.c_double, _P]),
        "serial_arm_mass_matrix": (None, [model, _P, _P]),
        "serial_arm_friction": (None, [model, _P, _P]),
        "serial_arm_forward_dynamics": (ctypes.c_int, [model, _P, _P, _P, _P, _P]),
        "serial_arm_energy": (ctypes.c_double, [model, _P, _P]),
    }
    for name, (restype, argtypes) in prototypes.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes
    return lib


def _array(values: Sequence[float] | np.ndarray, size: int, name: str) -> np.ndarray:
    array = np.ascontiguousarray(values, dtype=float).reshape(-1)
    if array.size != size:
        raise SerialArmError(f"{name}: expected {size} values, got {array.size}")
    return array


def _pointer(array: np.ndarray) -> ctypes._Pointer:
    return array.ctypes.data_as(_P)


class SerialArm:
    """The C dynamics of a :class:`SerialChain`: M(q), C q̇ + G, G, F and forward dynamics.

    Parameters
    ----------
    chain : SerialChain
        Kinematic and inertial data (from :func:`plant_models.urdf.read_urdf`).
    gravity : float
        g along −z of the base, m/s².
    friction_smoothing : float
        ε of the smooth Coulomb friction ``friction_i · tanh(q̇_i/ε)``, rad/s.
    payload_mass : float
        Point mass on the last link, kg.
    payload_com : sequence of 3 float
        Its position in the last link's frame, m.

    Raises
    ------
    SerialArmError
        With the C code's message naming the field and the joint.
    """

    def __init__(
        self,
        chain: SerialChain,
        gravity: float = 9.81,
        friction_smoothing: float = 0.05,
        payload_mass: float = 0.0,
        payload_com: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        n = chain.n
        self.n = n
        self._keep = {
            name: _array(getattr(chain, name), size * n, name)
            for name, size in (
                ("origin_xyz", 3),
                ("origin_rpy", 3),
                ("axis", 3),
                ("mass", 1),
                ("com", 3),
                ("inertia", 6),
                ("damping", 1),
                ("friction", 1),
            )
        }
        self._keep["payload_com"] = _array(payload_com, 3, "payload_com")
        parameters = _Parameters(
            n,
            *(_pointer(self._keep[name]) for name in list(self._keep)[:8]),
            float(friction_smoothing),
            float(gravity),
            float(payload_mass),
            _pointer(self._keep["payload_com"]),
        )
        self._model = _Model()
        message = ctypes.create_string_buffer(256)
        if _library().serial_arm_configure(
            ctypes.byref(self._model), ctypes.byref(parameters), message, 256
        ):
            raise SerialArmError(message.value.decode())
        self._work = np.zeros(n * n + 2 * n)

    def _vector(self, values: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
        return _array(values, self.n, name)

    def inverse_dynamics(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: bool = True
    ) -> np.ndarray:
        """RNEA: ``M q̈ + C q̇ (+ G)``, without friction."""
        q, qd, qdd = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        tau = np.zeros(self.n)
        _library().serial_arm_inverse_dynamics(
            ctypes.byref(self._model), _pointer(q), _pointer(qd), _pointer(qdd),
            1.0 if gravity else 0.0, _pointer(tau),
        )  # fmt: skip
        return tau

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q)."""
        zero = np.zeros(self.n)
        return self.inverse_dynamics(q, zero, zero)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """CRBA: M(q), (n, n)."""
        q = self._vector(q, "q")
        mass = np.zeros((self.n, self.n))
        _library().serial_arm_mass_matrix(ctypes.byref(self._model), _pointer(q), _pointer(mass))
        return mass

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """F(q̇) = damping q̇ + friction tanh(q̇/ε)."""
        qd = self._vector(qd, "qd")
        torque = np.zeros(self.n)
        _library().serial_arm_friction(ctypes.byref(self._model), _pointer(qd), _pointer(torque))
        return torque

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹ (τ − C q̇ − G − F)."""
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        qdd = np.zeros(self.n)
        status = _library().serial_arm_forward_dynamics(
            ctypes.byref(self._model), _pointer(q), _pointer(qd), _pointer(tau), _pointer(qdd),
            _pointer(self._work),
        )  # fmt: skip
        if status:
            raise SerialArmError("M(q) is not positive definite (a link without mass?)")
        return qdd

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic + potential energy, J (potential zero at z = 0 of the base)."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        return float(
            _library().serial_arm_energy(ctypes.byref(self._model), _pointer(q), _pointer(qd))
        )
