"""Floquet multipliers of a return map: its own fixed point and finite-difference Jacobian.

Generic: a walker supplies its return map ``P``, "state on the impact section -> state on the
next impact section" (e.g. the post-impact state of step i to that of step i+1, in section
coordinates: the full MuJoCo state minus the coordinate the section fixes). This module finds
the map's own fixed point (never an analytic one), differentiates P there by central
differences, and returns the eigenvalues of the Jacobian (the Floquet multipliers of the
limit cycle, eqs. (31)-(32) of Asano generalised to the full state).

``P`` may be given for many states at once (``many=True``: an (k, n) array in, (k, n) out),
so that all 2n perturbed states run as one lockstep MuJoCo batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ballwalk_sim.errors import NoGaitError
from ballwalk_sim.numerics import StepMapError, fixed_point_vector, jacobian_central

Map = Callable[[np.ndarray], np.ndarray]


@dataclass
class FloquetResult:
    """Fixed point, Jacobian and multipliers of a return map (section coordinates)."""

    labels: list[str]
    fixed_point: np.ndarray
    residual: float  # max |P(x*) - x*| in section units
    iterations: int
    delta: np.ndarray  # finite-difference step per coordinate
    jacobian: np.ndarray
    multipliers: np.ndarray  # eigenvalues, sorted by decreasing modulus
    fd_error: float  # max |J(delta) - J(delta/2)|: the finite-difference error estimate
    # (jacobian and multipliers are those with ``delta``; extra holds the delta/2 spectrum)
    extra: dict = field(default_factory=dict)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else 0.0

    def to_dict(self) -> dict:
        mult = self.multipliers
        return {
            "labels": self.labels,
            "fixed_point": self.fixed_point,
            "residual": self.residual,
            "iterations": self.iterations,
            "delta": self.delta,
            "jacobian": self.jacobian,
            "multipliers_real": mult.real,
            "multipliers_imag": mult.imag,
            "multipliers_abs": np.abs(mult),
            "spectral_radius": self.spectral_radius,
            "fd_error": self.fd_error,
            **_split_complex(self.extra),
        }


def _split_complex(obj):
    """JSON-ready copy: complex arrays and numbers become {"real": ..., "imag": ...}."""
    if isinstance(obj, dict):
        return {k: _split_complex(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_split_complex(v) for v in obj]
    if isinstance(obj, np.ndarray) and np.iscomplexobj(obj):
        return {"real": obj.real.copy(), "imag": obj.imag.copy()}
    if isinstance(obj, complex | np.complexfloating):
        return {"real": float(obj.real), "imag": float(obj.imag)}
    return obj


def as_many(step_map: Map, many: bool) -> Map:
    if many:
        return lambda X: np.asarray(step_map(np.atleast_2d(X)), dtype=float)
    return lambda X: np.array([np.asarray(step_map(x), dtype=float) for x in np.atleast_2d(X)])


def fixed_point(
    step_map: Map,
    x0: Sequence[float],
    *,
    many: bool = False,
    tol: float = 1e-10,
    max_iter: int = 20,
    delta: float | Sequence[float] = 1e-5,
    relax_iterations: int = 2,
) -> tuple[np.ndarray, float, int]:
    """Fixed point of P near x0 (numerics.fixed_point_vector: a few plain iterations, then
    scipy.optimize.root on P(x) - x with the central-difference Jacobian). Returns (x*,
    residual, map evaluations); NoGaitError where the map fails."""
    try:
        return fixed_point_vector(
            as_many(step_map, many),
            x0,
            delta,
            tol=tol,
            max_iter=max_iter,
            relax_iterations=relax_iterations,
        )
    except StepMapError as exc:
        raise NoGaitError(str(exc)) from None


def jacobian(step_many: Map, x: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian dP/dx at x (all 2n perturbed states in one call)."""
    try:
        return jacobian_central(step_many, x, delta)
    except StepMapError:
        raise NoGaitError(
            "the return map failed near its fixed point (perturbation too large?)"
        ) from None


def floquet(
    step_map: Map,
    x0: Sequence[float],
    *,
    labels: Sequence[str] | None = None,
    many: bool = False,
    delta: float | Sequence[float] = 1e-5,
    tol: float = 1e-10,
    find_fixed_point: bool = True,
    max_iter: int = 20,
) -> FloquetResult:
    """Floquet multipliers of the return map P at its fixed point near x0.

    delta: finite-difference step (per coordinate, in section units); the Jacobian is also
    computed with delta/2 and their difference reported as ``fd_error``.
    """
    x0 = np.asarray(x0, dtype=float)
    labels = list(labels) if labels is not None else [f"x{i}" for i in range(x0.size)]
    step_many = as_many(step_map, many)
    if find_fixed_point:
        x, res, it = fixed_point(step_map, x0, many=many, tol=tol, max_iter=max_iter, delta=delta)
    else:
        x, it = x0, 0
        res = float(np.max(np.abs(step_many(x)[0] - x)))
    d = np.broadcast_to(np.asarray(delta, dtype=float), x.shape).copy()
    J = jacobian(step_many, x, d)
    J2 = jacobian(step_many, x, d / 2)
    mult = linear_map_multipliers(J)
    mult2 = linear_map_multipliers(J2)
    return FloquetResult(
        labels,
        x,
        res,
        it,
        d,
        J,
        mult,
        float(np.max(np.abs(J - J2))),
        {
            "multipliers_half_delta": mult2,
            "multipliers_fd_change": float(np.max(np.abs(mult - mult2))),
        },
    )


def linear_map_multipliers(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of a linear return map, sorted by decreasing modulus (for predictions)."""
    mult = np.linalg.eigvals(np.asarray(A, dtype=float))
    return mult[np.argsort(-np.abs(mult), kind="stable")]
