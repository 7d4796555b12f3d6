"""FMU state: get/set and serialization round trips are exact, hostile bytes are rejected.

The serialized state is the one format of every C FMU we build (:mod:`fmukit.state`): magic,
version, variable count, GUID hash, phase, message, time, every variable value, the plant's own
state (x, the noise generator as two 32-bit halves, the noise sample) and an FNV-1a checksum.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmukit.state import HEADER_SIZE, state_checksum
from plant_models.parameters import RobotParameters
from plant_models.variables import VR

PARAMS = RobotParameters(noise_std=1e-3, noise_seed=42, t_change=1.5, theta0=(0.3, -0.2))


def pd_torque(t, outputs):
    return (-10.0 * (outputs[0] - 1.0) - 5.0 * outputs[2], -10.0 * outputs[1] - 5.0 * outputs[3])


def continue_run(plant, t0: float) -> np.ndarray:
    _, outputs = plant.run(pd_torque, t0 + 1.0, 0.01, start_time=t0)
    return outputs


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
    phase_at = HEADER_SIZE
    message_length = struct.unpack_from("<I", blob, phase_at + 4)[0]
    values_at = phase_at + 8 + message_length + 8  # after the phase, the message and the time
    count = struct.unpack_from("<I", blob, 12)[0]
    model_at = values_at + 8 * count + 8  # after the values and the model-state count K
    return {
        "empty": b"",
        "truncated": blob[:-1],
        "extended": blob + b"\0",
        "random": bytes(np.random.default_rng(0).integers(0, 256, len(blob), dtype=np.uint8)),
        "wrong magic": b"XXXX" + blob[4:],
        "wrong version": _forge(blob, 8, struct.pack("<I", 99)),
        "flipped payload byte": blob[:40] + bytes([blob[40] ^ 1]) + blob[41:],
        "forged negative mass": _forge(blob, values_at + 8 * VR["m[1]"], struct.pack("<d", -1.0)),
        "forged phase": _forge(blob, phase_at, struct.pack("<I", 12345)),
        "forged nan state": _forge(blob, model_at, struct.pack("<d", math.nan)),
    }


def _forge(blob: bytes, offset: int, value: bytes) -> bytes:
    """``blob`` with ``value`` written at ``offset`` and a correct checksum."""
    forged = bytearray(blob[:-8])
    forged[offset : offset + len(value)] = value
    return bytes(forged) + struct.pack("<Q", state_checksum(bytes(forged)))


@pytest.mark.parametrize(
    "case",
    ["empty", "truncated", "extended", "random", "wrong magic", "wrong version",
     "flipped payload byte", "forged negative mass", "forged phase", "forged nan state"],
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
    if case == "forged phase":
        assert "phase" in message
    if case == "forged nan state":
        assert "state x" in message
    # the instance is unharmed and still steps
    plant.slave.doStep(0.0, 0.01)
    assert np.all(np.isfinite(plant.outputs()))
    assert math.isclose(plant.slave.getRealStatus(2), 0.01)
