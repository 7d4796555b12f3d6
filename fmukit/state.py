"""The saved-state format of every FMU neurofmu builds, in Python.

The C plumbing (``csrc/fmi2_cosim.c``) writes and reads it for the C FMUs; the pythonfmu
controller uses this module, so a state saved by one controller FMU restores into the other.
Integers little-endian, doubles as their IEEE-754 bits, little-endian::

    "NFMUSTAT"  u32 version (2)  u32 variable count  u64 FNV-1a hash of the state identity
    u32 phase  u32 message length L  L bytes message (UTF-8)  f64 time
    f64 × variable count (every value, in value-reference order)
    u64 K  f64 × K (the model's own state)  u64 FNV-1a hash of every byte before it

Pure standard library: the pythonfmu FMU carries a copy of this module.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "HEADER_SIZE",
    "MAGIC",
    "VERSION",
    "Phase",
    "SavedState",
    "StateFormatError",
    "decode_state",
    "encode_state",
    "state_checksum",
]

MAGIC = b"NFMUSTAT"
VERSION = 2
#: Bytes before the phase: magic, version, variable count, identity hash.
HEADER_SIZE = 8 + 4 + 4 + 8
_MESSAGE_SIZE = 1024  # the C plumbing's message buffer, terminator included
_MAX_MODEL_STATE = 1 << 28


class Phase(IntEnum):
    """The FMI 2.0 co-simulation phase a state was saved in (the C plumbing's bit masks)."""

    INSTANTIATED = 1
    INITIALIZATION = 2
    STEP_COMPLETE = 4
    TERMINATED = 8
    ERROR = 16  #: exitInitializationMode failed; the message says why


class StateFormatError(ValueError):
    """The bytes are not a saved state of this FMU; the message says why (as the C plumbing)."""


@dataclass(frozen=True)
class SavedState:
    """A decoded saved state."""

    phase: Phase
    message: str
    time: float
    values: tuple[float, ...]
    model_state: tuple[float, ...]


def state_checksum(data: bytes) -> int:
    """FNV-1a (64 bit) of ``data``: the checksum that ends a serialised FMU state."""
    value = 0xCBF29CE484222325
    for byte in data:
        value = ((value ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return value


def encode_state(
    identity: str,
    phase: Phase,
    message: str,
    time: float,
    values: list[float],
    model_state: list[float],
) -> bytes:
    """The saved-state bytes (see the module docstring)."""
    text = message.encode("utf-8")[: _MESSAGE_SIZE - 1]
    body = b"".join(
        [
            MAGIC,
            struct.pack("<IIQ", VERSION, len(values), state_checksum(identity.encode())),
            struct.pack("<II", int(phase), len(text)),
            text,
            struct.pack(f"<{1 + len(values)}d", time, *values),
            struct.pack(f"<Q{len(model_state)}d", len(model_state), *model_state),
        ]
    )
    return body + struct.pack("<Q", state_checksum(body))


def decode_state(data: bytes, identity: str, n_variables: int) -> SavedState:
    """Check and decode saved-state bytes of an FMU with ``identity`` and ``n_variables``.

    Raises
    ------
    StateFormatError
        For anything but a well-formed state of that identity and size, with the reason the C
        plumbing gives.
    """
    data = bytes(data)
    if len(data) < 16 or data[:8] != MAGIC:
        raise StateFormatError("not a neurofmu FMU state")
    if struct.unpack_from("<Q", data, len(data) - 8)[0] != state_checksum(data[:-8]):
        raise StateFormatError("corrupted (checksum mismatch)")
    body = data[:-8]
    try:
        version, count, identity_hash = struct.unpack_from("<IIQ", body, 8)
        if version != VERSION:
            raise StateFormatError(f"unsupported format version (this FMU reads version {VERSION})")
        if count != n_variables:
            raise StateFormatError("saved by an FMU with other variables")
        if identity_hash != state_checksum(identity.encode()):
            raise StateFormatError(
                "saved by another FMU or another build of it (state identity differs)"
            )
        phase, length = struct.unpack_from("<II", body, HEADER_SIZE)
        if phase not in Phase.__members__.values():
            raise StateFormatError("unknown phase")
        at = HEADER_SIZE + 8
        if length >= _MESSAGE_SIZE or len(body) - at < length:
            raise StateFormatError("invalid message length")
        message = body[at : at + length].decode("utf-8", errors="replace")
        at += length
        (time,) = struct.unpack_from("<d", body, at)
        if not math.isfinite(time):
            raise StateFormatError("invalid time")
        values = struct.unpack_from(f"<{count}d", body, at + 8)
        at += 8 + 8 * count
        (model_count,) = struct.unpack_from("<Q", body, at)
    except struct.error as exc:
        raise StateFormatError("truncated") from exc
    at += 8
    if model_count > _MAX_MODEL_STATE or len(body) - at != 8 * model_count:
        raise StateFormatError("invalid size of the model state")
    initialized = phase in (Phase.STEP_COMPLETE, Phase.TERMINATED)
    if not initialized and model_count != 0:
        raise StateFormatError("model state present before initialisation")
    model_state = struct.unpack_from(f"<{model_count}d", body, at)
    return SavedState(Phase(phase), message, time, values, model_state)
