"""Seeded Gaussian sensor noise, bit-compatible with the plant FMU's C generator.

The generator is SplitMix64 (Steele, Lea & Flood 2014); normal samples come from the
Box–Muller transform, one sample per pair of uniforms. The C source in
``plant_models/c/twolinkrobot.c`` implements the same recurrence on ``uint64_t``, so the Python
twin reproduces the FMU's noisy outputs for the same ``noise_seed``.
"""

from __future__ import annotations

import math

MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_TWO_POW_M53 = 2.0**-53


def seed_state(seed: int) -> int:
    """Initial generator state for an FMI ``Integer`` seed (two's complement to 64 bits)."""
    return seed & MASK64


def splitmix64(state: int) -> tuple[int, int]:
    """Advance the SplitMix64 state; returns ``(new_state, 64-bit output)``."""
    state = (state + _GOLDEN) & MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return state, z ^ (z >> 31)


def normal(state: int) -> tuple[int, float]:
    """One standard normal sample (Box–Muller); returns ``(new_state, sample)``."""
    state, a = splitmix64(state)
    state, b = splitmix64(state)
    u1 = ((a >> 11) + 1) * _TWO_POW_M53  # in (0, 1]: the logarithm is finite
    u2 = (b >> 11) * _TWO_POW_M53  # in [0, 1)
    return state, math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def draw(state: int, std: float, count: int = 6) -> tuple[int, tuple[float, ...]]:
    """``count`` samples of N(0, std²); with ``std == 0`` no number is drawn (all zeros)."""
    if std == 0.0:
        return state, (0.0,) * count
    samples = []
    for _ in range(count):
        state, z = normal(state)
        samples.append(std * z)
    return state, tuple(samples)
