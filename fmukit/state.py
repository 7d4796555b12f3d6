"""The saved-state format of every C FMU neurofmu builds (``csrc/fmi2_cosim.c``).

Integers little-endian, doubles as their IEEE-754 bits, little-endian::

    "NFMUSTAT"  u32 version (2)  u32 variable count  u64 FNV-1a hash of the GUID
    u32 phase  u32 message length L  L bytes message  f64 time
    f64 × variable count (every value, in value-reference order)
    u64 K  f64 × K (the model's own state)  u64 FNV-1a hash of every byte before it
"""

from __future__ import annotations

__all__ = ["HEADER_SIZE", "MAGIC", "VERSION", "state_checksum"]

MAGIC = b"NFMUSTAT"
VERSION = 2
#: Bytes before the phase: magic, version, variable count, GUID hash.
HEADER_SIZE = 8 + 4 + 4 + 8


def state_checksum(data: bytes) -> int:
    """FNV-1a (64 bit) of ``data``: the checksum that ends a serialised FMU state."""
    value = 0xCBF29CE484222325
    for byte in data:
        value = ((value ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return value
