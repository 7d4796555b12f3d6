"""FMU state: get/set and serialization round trips are exact, hostile bytes are rejected.

The serialized state is a 16-byte header (magic, version, payload size, FNV-1a checksum, all
uint32) followed by the raw ``ModelData`` struct (parameters, τ, time, state, noise generator,
noise sample, outputs).
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from plant_models.parameters import RobotParameters

PARAMS = RobotParameters(noise_std=1e-3, noise_seed=42, t_change=1.5, theta0=(0.3, -0.2))


def pd_torque(t, outputs):
    return (-10.0 * (outputs[0] - 1.0) - 5.0 * outputs[2], -10.0 * outputs[1] - 5.0 * outputs[3])


def continue_run(plant, t0: float) -> np.ndarray:
    _, outputs = plant.run(pd_torque, t0 + 1.0, 0.01, start_time=t0)
    return outputs


def fnv1a(data: bytes) -> int:
    value = 2166136261
    for byte in data:
        value = ((value ^ byte) * 16777619) & 0xFFFFFFFF
    return value


def test_get_and_set_state_replays_bit_identically(plant):
    plant.initialize(PARAMS)
    plant.run(pd_torque, 1.0, 0.01)
    saved = plant.slave.getFMUstate()
    first = continue_run(plant, 1.0)
    plant.slave.setFMUstate(saved)
    second = continue_run(plant, 1.0)
    plant.slave.freeFMUstate(saved)
    np.testing.assert_array_equal(first, second)
    assert np.std(first[:, 0] - first[:, 0].mean()) > 0  # the run is not trivial


def test_serialized_state_restores_in_another_instance(make_plant):
    source, target = make_plant("source"), make_plant("target")
    source.initialize(PARAMS)
    source.run(pd_torque, 1.0, 0.01)
    blob = source.slave.serializeFMUstate(source.slave.getFMUstate())
    first = continue_run(source, 1.0)
    target.initialize(RobotParameters())  # different parameters: the state carries them
    state = target.slave.deSerializeFMUstate(blob)
    target.slave.setFMUstate(state)
    second = continue_run(target, 1.0)
    np.testing.assert_array_equal(first, second)
    again = target.slave.serializeFMUstate(target.slave.deSerializeFMUstate(blob))
    assert again == blob


def hostile_blobs(blob: bytes) -> dict[str, bytes]:
    header, payload = blob[:16], blob[16:]
    negative_mass = payload[:M1_OFFSET] + struct.pack("<d", -1.0) + payload[M1_OFFSET + 8 :]
    return {
        "empty": b"",
        "truncated": blob[:-1],
        "extended": blob + b"\0",
        "random": bytes(np.random.default_rng(0).integers(0, 256, len(blob), dtype=np.uint8)),
        "wrong magic": b"XXXX" + blob[4:],
        "wrong version": header[:4] + struct.pack("<I", 99) + blob[8:],
        "flipped payload byte": header + bytes([payload[0] ^ 1]) + payload[1:],
        "forged negative mass": header[:12] + struct.pack("<I", fnv1a(negative_mass))
        + negative_mass,
        "forged mode": _forge(header, payload, MODE_OFFSET, struct.pack("<i", 12345)),
        "forged nan state": _forge(header, payload, X_OFFSET, struct.pack("<d", math.nan)),
    }  # fmt: skip


#: Layout of ModelData (twolinkrobot.h): the plant header (int32 mode, int32 reserved,
#: start_time, time), 25 parameter doubles, int32 seed, int32 reserved, tau[2], x[4], ...
MODE_OFFSET = 0
M1_OFFSET = 24  # m[1], the first parameter
X_OFFSET = 24 + 25 * 8 + 8 + 2 * 8


def _forge(header: bytes, payload: bytes, offset: int, value: bytes) -> bytes:
    """A correctly checksummed payload with ``value`` written at ``offset``."""
    forged = bytearray(payload)
    forged[offset : offset + len(value)] = value
    return header[:12] + struct.pack("<I", fnv1a(bytes(forged))) + bytes(forged)


@pytest.mark.parametrize(
    "case",
    ["empty", "truncated", "extended", "random", "wrong magic", "wrong version",
     "flipped payload byte", "forged negative mass", "forged mode", "forged nan state"],
)  # fmt: skip
def test_hostile_serialized_state_gives_error_not_crash(plant, case):
    plant.initialize(PARAMS)
    blob = plant.slave.serializeFMUstate(plant.slave.getFMUstate())
    with pytest.raises(FMICallException) as raised:
        plant.slave.deSerializeFMUstate(hostile_blobs(blob)[case])
    assert raised.value.status == 3
    message = plant.errors()[-1]
    assert message.startswith("fmi2DeSerializeFMUstate")
    if case == "forged negative mass":
        assert "m[1]" in message
    if case == "forged mode":
        assert "mode" in message
    if case == "forged nan state":
        assert "state x" in message
    # the instance is unharmed and still steps
    plant.slave.doStep(0.0, 0.01)
    assert np.all(np.isfinite(plant.outputs()))
    assert math.isclose(plant.slave.getRealStatus(2), 0.01)
