"""Checks of the resources an FMU takes from its host: memory, and the serialisation buffer.

``memory-freed`` measures the worker's resident memory (Linux ``/proc/self/statm``) around
many instantiate/initialize/free cycles: memory an FMU allocates and touches in every cycle
without freeing it grows with the cycles; memory it allocates but never touches is not seen.
``state-serialize-bounds`` serializes into a buffer of the announced size between two guard
regions of a known pattern, which fmpy's own buffer cannot show.
"""

from __future__ import annotations

import ctypes
import gc
import os
from pathlib import Path

from fmpy.fmi2 import fmi2Byte

from .behaviour_checks import _EndedEarly, _run_to_midway
from .checks import CheckContext, Outcome, register
from .harness import CheckFailure, FmuUnderTest, fmt_time

MEMORY_BOUND = 16 * 2**20  # bytes of growth allowed in all, whatever the number of cycles
WARM_UP_CYCLES = 3  # first instances may fill caches and pools once
GUARD_BYTES = 4096
GUARD_PATTERNS = (0xA5, 0x5A)  # a byte written with one of them is caught by the other
_MB = 2**20


def _resident() -> int | None:
    """Resident memory of this process in bytes (None where it cannot be read)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE")


def _cycle(fut: FmuUnderTest) -> None:
    """Instantiate, set up, initialize, terminate and free one instance."""
    instance = fut.new_instance([])
    instance.start()
    instance.close()


@register(
    "memory-freed",
    "behaviour",
    "instantiate/initialize/free cycles give their memory back",
    clause="FMI 2.0 §2.1.5 (fmi2FreeInstance disposes of the instance and frees all the memory "
    "and other resources the instance functions allocated)",
)
def memory_freed(ctx: CheckContext) -> Outcome:
    """Resident memory may grow by at most :data:`MEMORY_BOUND` over ``memory_cycles`` cycles."""
    if _resident() is None:
        return Outcome.skip("the resident memory of a process cannot be read on this platform")
    fut = ctx.fmu_under_test()
    cycles = ctx.options.memory_cycles
    for _ in range(WARM_UP_CYCLES):
        _cycle(fut)
    gc.collect()
    before = _resident()
    for _ in range(cycles):
        _cycle(fut)
    gc.collect()
    growth = _resident() - before
    per_cycle = growth / cycles
    text = (
        f"resident memory grew by {growth / _MB:.1f} MB over {cycles} instantiate/initialize/"
        f"free cycles ({per_cycle / _MB:.3f} MB per cycle)"
    )
    if growth > MEMORY_BOUND:
        raise CheckFailure(
            f"{text}; expected at most {MEMORY_BOUND // _MB} MB in all, whatever the number of "
            "cycles (memory not freed by fmi2FreeInstance?)",
            growth_bytes=growth,
            per_cycle_bytes=per_cycle,
        )
    return Outcome.ok(
        f"{text} after {WARM_UP_CYCLES} warm-up cycles: within {MEMORY_BOUND // _MB} MB",
        growth_bytes=growth,
        per_cycle_bytes=per_cycle,
    )


def _touched(raw: bytes, pattern: int, size: int) -> str | None:
    """Where the bytes around the ``size`` bytes in the middle of ``raw`` lost ``pattern``."""
    before = [i for i in range(GUARD_BYTES) if raw[i] != pattern]
    after = [i for i in range(GUARD_BYTES) if raw[GUARD_BYTES + size + i] != pattern]
    found = []
    if after:
        i = after[0]
        found.append(
            f"{len(after)} byte(s) after its end changed (the first at offset {size + i}: "
            f"0x{pattern:02x} → 0x{raw[GUARD_BYTES + size + i]:02x})"
        )
    if before:
        i = before[-1]
        found.append(
            f"{len(before)} byte(s) before its start changed (the nearest at offset "
            f"{i - GUARD_BYTES}: 0x{pattern:02x} → 0x{raw[i]:02x})"
        )
    return "; ".join(found) or None


@register(
    "state-serialize-bounds",
    "behaviour",
    "fmi2SerializeFMUstate writes only the bytes fmi2SerializedFMUstateSize announced",
    clause="FMI 2.0 §2.1.8 (fmi2SerializedFMUstateSize returns the size of the byte vector "
    "that fmi2SerializeFMUstate then fills)",
)
def state_serialize_bounds(ctx: CheckContext) -> Outcome:
    """Serialize a mid-run state into exactly the announced size, between guard regions."""
    fut = ctx.fmu_under_test()
    if not fut.cosim.canSerializeFMUstate:
        return Outcome.skip("canSerializeFMUstate=false (not claimed)")
    try:
        _, instance, t_snap, _ = _run_to_midway(fut, ctx)
    except _EndedEarly as early:
        return Outcome.skip(f"no state to take: {early}")
    state = instance.get_state()
    slave = instance.slave
    size = ctypes.c_size_t()
    slave.fmi2SerializedFMUstateSize(slave.component, state, ctypes.byref(size))
    n = size.value
    problems = []
    for pattern in GUARD_PATTERNS:
        total = 2 * GUARD_BYTES + n
        buffer = ctypes.create_string_buffer(bytes([pattern]) * total, total)
        start = ctypes.cast(ctypes.addressof(buffer) + GUARD_BYTES, ctypes.POINTER(fmi2Byte))
        slave.fmi2SerializeFMUstate(slave.component, state, start, n)
        touched = _touched(buffer.raw, pattern, n)
        if touched:
            problems.append(touched)
    slave.freeFMUstate(state)
    instance.close()
    if problems:
        raise CheckFailure(
            f"fmi2SerializeFMUstate of the state at t={fmt_time(t_snap)} wrote outside the "
            f"{n} bytes fmi2SerializedFMUstateSize announced (expected the {GUARD_BYTES} guard "
            f"bytes on either side untouched): {problems[0]}",
            announced_bytes=n,
        )
    return Outcome.ok(
        f"the state at t={fmt_time(t_snap)} serialized into exactly the {n} bytes announced "
        f"({GUARD_BYTES} guard bytes on either side untouched)",
        announced_bytes=n,
    )
