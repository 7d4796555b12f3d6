"""Configuration of the dynamic neural network identifier (2)/(84) and its learning law (15)–(17).

Every value is validated once, in ``__post_init__`` (so also after ``dataclasses.replace``);
an invalid value raises :class:`~fmu_controller.errors.ConfigurationError` naming the field.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from fmu_controller.activations import ActivationParameters, bound_vector
from fmu_controller.errors import ConfigurationError

__all__ = ["IdentifierConfig", "SingularWeightWarning"]


_MAX_SUBSTEPS = 10_000


class SingularWeightWarning(UserWarning):
    """r ≥ σmin(W2⁰): the ball ‖W2 − W2⁰‖_F ≤ r keeps W2 ≠ 0 but W2 may become singular."""


def _matrix(name: str, value: object, n: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ConfigurationError(name, "must be a real matrix") from exc
    if array.shape != (n, n):
        raise ConfigurationError(name, f"must have shape ({n}, {n}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(name, "must be finite (no NaN or inf)")
    array.setflags(write=False)
    return array


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ConfigurationError(name, f"must be a real number, got {type(value).__name__}")
    try:
        number = float(value)
    except OverflowError as exc:
        raise ConfigurationError(name, "is too large") from exc
    if math.isnan(number):
        raise ConfigurationError(name, "must not be NaN")
    return number


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ConfigurationError(name, f"must be a bool, got {type(value).__name__}")
    return bool(value)


def _check_learning_rate(name: str, matrix: np.ndarray) -> None:
    """K1P, K2P must be products K·P of two symmetric positive-definite matrices (Remark 5).

    Such a product is similar to a symmetric positive-definite matrix, so its eigenvalues are
    real and positive; that is what is checked.
    """
    eigenvalues = np.linalg.eigvals(matrix)
    scale = float(np.max(np.abs(eigenvalues)))
    if np.max(np.abs(eigenvalues.imag)) > 1e-10 * scale or not np.all(eigenvalues.real > 0):
        raise ConfigurationError(
            name,
            "must be positive definite (a product K·P of symmetric positive-definite matrices, "
            f"Remark 5: real positive eigenvalues), eigenvalues are {np.round(eigenvalues, 6)}",
        )


def _odd_one_out(channels: int, w2_0: object) -> str:
    """Which of ``a_matrix`` and ``activation`` disagrees with the size the other fields have
    (W2⁰'s): the one to name when the two differ."""
    try:
        agrees = np.shape(w2_0) == (channels, channels)
    except ValueError:  # a ragged W2⁰: the activation's channels decide
        agrees = True
    return "a_matrix" if agrees else "activation"


@dataclass(frozen=True, eq=False)
class IdentifierConfig:
    """Identifier (2)/(84) parameters: learning law (15), dead zone (17), projection (16).

    Attributes
    ----------
    a_matrix : np.ndarray
        A of (2), shape (n, n), Hurwitz. n is taken from it.
    activation : ActivationParameters
        a, b, c of the activations (4), (5), length n.
    k1p, k2p : np.ndarray
        Learning rates K1P, K2P of (15) (Remark 5: only the products matter), shape (n, n),
        real positive eigenvalues.
    eta : float
        η ≥ 0, bound of the unmodelled dynamics (11); sets the dead zone (17).
    q0 : np.ndarray
        Q0 = Q0ᵀ > 0 of (12), (17), (19).
    r : float
        Radius of the projection ball ‖W2 − W2⁰‖_F ≤ r of (16); 0 < r < ‖W2⁰‖_F. A
        :class:`SingularWeightWarning` is issued when r ≥ σmin(W2⁰).
    w1_0, w2_0 : np.ndarray
        Initial (and, for W2, projection-centre) weights W1⁰, W2⁰, shape (n, n).
    input_bound : float or np.ndarray
        Bounds b_i of the saturation γ (3), one per channel (a scalar means the same for every
        channel); ``math.inf`` = no saturation. Stored as a read-only vector of n.
    series_parallel : bool
        True: activations evaluated at the measured state, σ(x), φ(x) (84); False: parallel
        form σ(x̂), φ(x̂) (2).
    substeps : int
        Number of RK4 sub-steps per :func:`fmu_controller.identifier.advance` call, 1 … 10,000.
    learning : bool
        False freezes the weights (pure simulation of the neural model).
    """

    a_matrix: np.ndarray
    activation: ActivationParameters
    k1p: np.ndarray
    k2p: np.ndarray
    eta: float
    q0: np.ndarray
    r: float
    w1_0: np.ndarray
    w2_0: np.ndarray
    input_bound: np.ndarray | float
    series_parallel: bool
    substeps: int
    learning: bool = True
    _dead_zone_threshold: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        setattr_ = object.__setattr__
        try:
            a = np.array(self.a_matrix, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigurationError("a_matrix", "must be a real matrix") from exc
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
            raise ConfigurationError("a_matrix", f"must be square, got shape {a.shape}")
        n = a.shape[0]
        if not isinstance(self.activation, ActivationParameters):
            raise ConfigurationError("activation", "must be an ActivationParameters")
        if self.activation.n != n:
            raise ConfigurationError(
                _odd_one_out(self.activation.n, self.w2_0),
                f"a_matrix is {n}×{n} but the activation has {self.activation.n} channels",
            )
        a = _matrix("a_matrix", a, n)
        spectral_abscissa = float(np.max(np.linalg.eigvals(a).real))
        if not spectral_abscissa < 0.0:
            raise ConfigurationError(
                "a_matrix", f"must be Hurwitz (stable), max Re λ = {spectral_abscissa:.6g}"
            )
        setattr_(self, "a_matrix", a)

        for name in ("k1p", "k2p"):
            matrix = _matrix(name, getattr(self, name), n)
            _check_learning_rate(name, matrix)
            setattr_(self, name, matrix)

        eta = _real("eta", self.eta)
        if not (eta >= 0.0 and math.isfinite(eta)):
            raise ConfigurationError("eta", f"must be finite and >= 0, got {eta}")
        setattr_(self, "eta", eta)

        q0 = _matrix("q0", self.q0, n)
        if np.max(np.abs(q0 - q0.T)) > 1e-12 * max(1.0, float(np.max(np.abs(q0)))):
            raise ConfigurationError("q0", "must be symmetric")
        lambda_min_q0 = float(np.linalg.eigvalsh(q0)[0])
        if not lambda_min_q0 > 0.0:
            raise ConfigurationError(
                "q0", f"must be positive definite, smallest eigenvalue {lambda_min_q0:.6g}"
            )
        setattr_(self, "q0", q0)

        setattr_(self, "w1_0", _matrix("w1_0", self.w1_0, n))
        w2_0 = _matrix("w2_0", self.w2_0, n)
        setattr_(self, "w2_0", w2_0)

        r = _real("r", self.r)
        w2_0_norm = float(np.linalg.norm(w2_0))
        if not (r > 0.0 and math.isfinite(r)):
            raise ConfigurationError("r", f"must be finite and > 0, got {r}")
        if not r < w2_0_norm:
            raise ConfigurationError(
                "r", f"must be < ‖W2⁰‖_F = {w2_0_norm:.6g} so that W2 ≠ 0 (16), got {r}"
            )
        sigma_min = float(np.linalg.svd(w2_0, compute_uv=False)[-1])
        if r >= sigma_min:
            warnings.warn(
                f"r = {r} >= σmin(W2⁰) = {sigma_min:.6g}: W2 stays nonzero but may become "
                "singular inside the projection ball; r < σmin(W2⁰) keeps it invertible",
                SingularWeightWarning,
                stacklevel=3,
            )
        setattr_(self, "r", r)

        setattr_(self, "input_bound", bound_vector("input_bound", self.input_bound, n))

        setattr_(self, "series_parallel", _flag("series_parallel", self.series_parallel))
        if (
            isinstance(self.substeps, bool)
            or not isinstance(self.substeps, int | np.integer)
            or not 1 <= self.substeps <= _MAX_SUBSTEPS
        ):
            raise ConfigurationError(
                "substeps", f"must be an integer in [1, {_MAX_SUBSTEPS}], got {self.substeps!r}"
            )
        setattr_(self, "substeps", int(self.substeps))
        setattr_(self, "learning", _flag("learning", self.learning))
        setattr_(self, "_dead_zone_threshold", eta / lambda_min_q0)

    def __setstate__(self, state: dict) -> None:
        """Unpickling / deepcopy (e.g. into worker processes): keep the arrays read-only."""
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        self.__dict__.update(state)

    @property
    def n(self) -> int:
        """Dimension of the neural state."""
        return self.a_matrix.shape[0]

    @property
    def dead_zone_threshold(self) -> float:
        """η / λmin(Q0): learning stops while ‖Δ‖² ≤ this value (17)."""
        return self._dead_zone_threshold

    @classmethod
    def paper(cls, n: int = 2, **changes: object) -> IdentifierConfig:
        """The identifier of Section 4 (84), for n = 2 as printed and channel by channel for n.

        n = 2: A = diag(−1.5, −1), a = b = 2, c = 1/2, W1⁰ = [[0.51, 3.8], [−2.3, 1.51]],
        W2⁰ = [[3.12, −2.78], [5.52, −4.021]], η = 0.1, r = 5, K1P = K2P = diag(5, 2),
        Q0 = I, series-parallel (σ(x), φ(x)), no input saturation, one RK4 sub-step.
        Note that r = 5 ≥ σmin(W2⁰) ≈ 0.35 (W2⁰ is nearly singular), so this configuration
        issues a :class:`SingularWeightWarning`.

        Other n: the per-channel settings repeat the paper's two channels (A = −diag(1.5, 1,
        1.5, …), K1P = K2P = diag(5, 2, 5, …), a = b = 2, c = 1/2, η = 0.1, Q0 = I). The
        weights W1⁰, W2⁰ and the radius r came from the paper's Remark-4 search on its own
        two-link arm and do not generalise: for n ≠ 2 they must be given in ``changes``.
        Keyword ``changes`` override any field.

        Raises
        ------
        ConfigurationError
            For n ≠ 2 without ``w1_0``, ``w2_0`` and ``r`` (naming the first one missing).
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ConfigurationError("n", f"must be a positive integer, got {n!r}")
        rates = np.diag(np.resize([5.0, 2.0], n))
        fields: dict[str, object] = {
            "a_matrix": np.diag(-np.resize([1.5, 1.0], n)),
            "activation": ActivationParameters.paper(n),
            "k1p": rates,
            "k2p": rates,
            "eta": 0.1,
            "q0": np.eye(n),
            "input_bound": math.inf,
            "series_parallel": True,
            "substeps": 1,
        }
        if n == 2:
            fields["r"] = 5.0
            fields["w1_0"] = np.array([[0.51, 3.8], [-2.3, 1.51]])
            fields["w2_0"] = np.array([[3.12, -2.78], [5.52, -4.021]])
        else:
            for name in ("w1_0", "w2_0", "r"):
                if name not in changes:
                    raise ConfigurationError(
                        name,
                        f"the paper's W1⁰, W2⁰ and r (Section 4) are for n = 2: for n = {n} "
                        "give w1_0, w2_0 and r (for example from the Remark-4 search)",
                    )
        fields.update(changes)
        return cls(**fields)  # type: ignore[arg-type]
