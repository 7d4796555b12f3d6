"""Offline search of the initial weights W1⁰, W2⁰ (Remark 4).

Remark 4: start from any W1⁰, W2⁰; identify over a window of length T0; if the window's error
decreased, take W1(T0), W2(T0) as the new initial weights and repeat; stop otherwise.

Error measure. The literal rule compares ‖Δ(T0)‖ with ‖Δ(0)‖; with the natural start
x̂(0) = x(0) we have Δ(0) = 0 and the rule stops at once. We therefore measure each window by
the RMS identification error over the window,

    e = ( (1/N) Σ_{k=1..N} ‖x̂(t_k) − x(t_k)‖² )^{1/2},

the discrete form of the left side of (19) (with Q0 = I), and keep the end weights while e
decreases from one window to the next. Every window replays the same recorded data from
x̂(0) = x(0); the projection ball of (16) is centred on the window's initial W2⁰. End weights
inside the excluded ball ``‖W2(T0)‖_F ≤ r`` are not admissible as the next centre ((16) needs
``r < ‖W2⁰‖_F``); they are projected radially to ``‖W2⁰‖_F = 1.1·r`` (:func:`admissible_w2`)
instead of ending the search.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np

from fmu_controller.errors import ConfigurationError
from fmu_controller.identifier import IdentifierState, advance
from fmu_controller.identifier_config import IdentifierConfig, SingularWeightWarning

__all__ = [
    "ADMISSIBLE_MARGIN",
    "WeightSearchResult",
    "admissible_w2",
    "search_initial_weights",
    "window_rms_error",
]


@dataclass(frozen=True)
class WeightSearchResult:
    """Outcome of :func:`search_initial_weights`.

    Attributes
    ----------
    w1, w2 : np.ndarray
        The initial weights of the window with the smallest error (the last accepted ones).
    window_errors : tuple[float, ...]
        RMS identification error of every window run, in order; window k started from the end
        weights of window k − 1.
    accepted : int
        Index of the window whose initial weights are returned.
    stop_reason : str
        ``"error stopped decreasing"``, ``"max_windows reached"`` or the configuration problem
        that prevented the next window (e.g. r ≥ ‖W2(T0)‖_F).
    """

    w1: np.ndarray
    w2: np.ndarray
    window_errors: tuple[float, ...]
    accepted: int
    stop_reason: str

    def apply(self, config: IdentifierConfig) -> IdentifierConfig:
        """``config`` with W1⁰, W2⁰ replaced by the found weights."""
        return dataclasses.replace(config, w1_0=self.w1, w2_0=self.w2)


ADMISSIBLE_MARGIN = 1.1
"""A projected W2⁰ gets the norm ``ADMISSIBLE_MARGIN · r`` (just outside the excluded ball)."""


def admissible_w2(w2: np.ndarray, r: float) -> tuple[np.ndarray, float | None]:
    """Project end weights W2(T0) into the admissible set of W2⁰, ``‖W2⁰‖_F > r`` (16).

    The projection (16) keeps ``‖W2 − W2⁰‖_F ≤ r`` and needs ``r < ‖W2⁰‖_F`` so that W2 never
    reaches 0. Within a window W2 may end anywhere in the ball, also at ``‖W2(T0)‖_F ≤ r``,
    which is then not admissible as the next window's centre. Such a W2 is scaled along its own
    direction to the norm ``ADMISSIBLE_MARGIN · r`` (the nearest admissible point, up to the
    margin); an admissible W2 is returned unchanged.

    Returns
    -------
    (W2⁰, norm) : the admissible weights and the norm of ``w2`` if it was projected, else None.
    """
    norm = float(np.linalg.norm(w2))
    if norm > r:
        return w2, None
    if norm == 0.0:
        raise ConfigurationError("w2_0", "W2 = 0 has no direction to project along")
    return w2 * (ADMISSIBLE_MARGIN * r / norm), norm


def _check_record(
    config: IdentifierConfig, x: np.ndarray, u: np.ndarray, dx: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    n = config.n
    if x.ndim != 2 or x.shape[1] != n or x.shape[0] < 2:
        raise ValueError(f"x must have shape (N + 1, {n}) with N >= 1, got {x.shape}")
    if u.shape != (x.shape[0] - 1, n):
        raise ValueError(f"u must have shape ({x.shape[0] - 1}, {n}), got {u.shape}")
    if dx is not None:
        dx = np.asarray(dx, dtype=float)
        if dx.shape != u.shape:
            raise ValueError(f"dx must have shape {u.shape}, got {dx.shape}")
    return x, u, dx


def window_rms_error(
    config: IdentifierConfig,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    *,
    dx: np.ndarray | None = None,
) -> tuple[float, IdentifierState]:
    """Identify over one recorded window from x̂(0) = x(0), W = (W1⁰, W2⁰) of ``config``.

    Parameters
    ----------
    config : IdentifierConfig
    x : np.ndarray
        Plant states x(t_0), …, x(t_N), shape (N + 1, n), t_k = k·dt.
    u : np.ndarray
        Inputs held over [t_k, t_k+1), shape (N, n).
    dt : float
        Sample period.
    dx : np.ndarray, optional
        Measured derivatives ẋ(t_k), shape (N, n) (see :func:`~fmu_controller.identifier.advance`).

    Returns
    -------
    (float, IdentifierState)
        The RMS error ((1/N) Σ_{k=1..N} ‖x̂(t_k) − x(t_k)‖²)^{1/2} and the state at t_N.
    """
    x, u, dx = _check_record(config, x, u, dx)
    state = IdentifierState.initial(config, x[0])
    squared = 0.0
    for k in range(u.shape[0]):
        state, _ = advance(config, state, x[k], u[k], dt, dx=None if dx is None else dx[k])
        delta = state.x_hat - x[k + 1]
        squared += float(delta @ delta)
    return float(np.sqrt(squared / u.shape[0])), state


def search_initial_weights(
    config: IdentifierConfig,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    *,
    dx: np.ndarray | None = None,
    max_windows: int = 20,
) -> WeightSearchResult:
    """Remark 4: repeat the identification over the window [0, T0 = N·dt] while its error drops.

    Window 0 starts from ``config.w1_0``, ``config.w2_0``; window k + 1 starts from the end
    weights of window k. The search stops at the first window whose RMS error
    (:func:`window_rms_error`) is not smaller than the previous one, or after ``max_windows``.

    Parameters
    ----------
    config : IdentifierConfig
        Identifier settings (learning must be on); its W1⁰, W2⁰ are the starting weights.
    x, u, dt, dx
        The recorded window, as for :func:`window_rms_error`.
    max_windows : int
        Maximum number of windows run (≥ 1).

    Returns
    -------
    WeightSearchResult
        The initial weights of the best window (the last one accepted) and all window errors.
    """
    if not config.learning:
        raise ConfigurationError("learning", "must be True for the weight search (Remark 4)")
    if max_windows < 1:
        raise ValueError(f"max_windows must be >= 1, got {max_windows}")
    x, u, dx = _check_record(config, x, u, dx)
    errors: list[float] = []
    best, best_index = config, 0
    window = config
    reason = "max_windows reached"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularWeightWarning)  # already issued for `config`
        for _ in range(max_windows):
            error, end = window_rms_error(window, x, u, dt, dx=dx)
            errors.append(error)
            if len(errors) > 1 and not error < errors[-2]:
                reason = "error stopped decreasing"
                break
            best, best_index = window, len(errors) - 1
            try:
                w2_next, _ = admissible_w2(end.w2, window.r)
                window = dataclasses.replace(window, w1_0=end.w1, w2_0=w2_next)
            except ConfigurationError as exc:
                reason = f"next window not possible: {exc}"
                break
    return WeightSearchResult(
        w1=best.w1_0.copy(),
        w2=best.w2_0.copy(),
        window_errors=tuple(errors),
        accepted=best_index,
        stop_reason=reason,
    )
