"""Nondimensionalisation: a force scale and a length scale per problem (docs/grasp_forces.md, "Scale").

Solvers have absolute tolerances and fixed thresholds, so a problem posed in µN or GN,
or on a grasp of micrometres or kilometres, would be decided differently from the same
problem in newtons and centimetres. :func:`grasp_forces.solve` therefore hands the
backend the problem in units of F newtons and L metres — positions, μ_t and moments
divided by L, forces, f_max and the wrench divided by F — and multiplies x back. Both
scales are powers of two, so the conversion itself is exact. Problems whose scales lie in
the band around SI units where the solvers are accurate are solved as given.

Φ = tr(W_p P + W_i P⁻¹) (the ``"bhm"`` objective) is not homogeneous in the forces: in
units of F N the same function needs the weights (F W_p, W_i/F), and solving it so is no
more accurate than in newtons, so Φ keeps newtons and only its lengths are rescaled
(docs/bhm.md, "Scale").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from grasp_forces.grasp import Grasp
from grasp_forces.validation import norm

#: log₂ of the force scale (N) within which a problem is solved as given.
FORCE_BAND = (-3, 3)
#: log₂ of the length scale (m) within which a problem is solved as given (any objective:
#: lengths never enter Φ, whose blocks hold forces and μ m_n/μ_t only).
LENGTH_BAND = (-10, 10)
#: The force magnitudes solved as given: 2^(low − ½) ≤ ‖f‖ + ‖τ‖/L < 2^(high + ½), the
#: magnitudes whose rounded exponent lies in :data:`FORCE_BAND`.
_FORCE_LOW, _FORCE_HIGH = (
    math.ldexp(math.sqrt(2.0), n) for n in (FORCE_BAND[0] - 1, FORCE_BAND[1])
)


def _exponent(value: float) -> int:
    """The integer n with 2ⁿ nearest to ``value`` > 0 on a log scale."""
    return round(math.log2(value))


def _length_exponent(grasp: Grasp) -> tuple[float, int]:
    """(L, its exponent, 0 inside :data:`LENGTH_BAND`): L the largest contact distance from the origin."""
    size = grasp.default_torque_scale()
    length = _exponent(size)
    return size, 0 if LENGTH_BAND[0] <= length <= LENGTH_BAND[1] else length


@dataclass(frozen=True)
class Scaling:
    """A problem in units of ``force`` N and ``length`` m (both powers of two)."""

    length: float
    force: float

    def grasp(self, grasp: Grasp) -> Grasp:
        """The grasp in these units, kept with the grasp (:meth:`Grasp.derived`)."""
        key = ("scaled", self.length, self.force if grasp.limited else None)  # only f_max is in N
        return grasp.derived(key, lambda g: g.scaled(self.length, self.force))

    def wrench(self, wrench: np.ndarray) -> np.ndarray:
        """(f/F, τ/(F L))."""
        w = wrench / self.force
        w[3:] /= self.length
        return w

    def grasp_and_units(self, grasp: Grasp) -> tuple[Grasp, np.ndarray]:
        """(:meth:`grasp`, :meth:`units`) of ``grasp``."""
        return self.grasp(grasp), self.units(grasp)

    def units(self, grasp: Grasp) -> np.ndarray:
        """Per coordinate of x, its unit: F for forces, F L for soft-finger spin moments."""
        key = ("units", self.length, self.force)
        return grasp.derived(key, lambda g: _units(g, self.length, self.force))


def _units(grasp: Grasp, length: float, force: float) -> np.ndarray:
    units = np.full(grasp.m, force)
    for offset, contact in zip(grasp.offsets, grasp.contacts):
        if contact.model == "sf":
            units[offset + 3] = force * length
    units.setflags(write=False)
    return units


#: Objectives homogeneous in the forces: their minimiser only scales with the force unit.
#: Φ (``"bhm"``) is not, and keeps newtons (module docstring).
HOMOGENEOUS = ("min_normal", "min_norm")


def problem_scaling(grasp: Grasp, wrench: np.ndarray, objective: str) -> Scaling | None:
    """The units to solve (grasp, wrench) in, or None to solve it as given.

    Length scale: the largest contact distance from the object origin (1 m when every
    contact is at it). Force scale: ‖f‖ + ‖τ‖/L of the wrench, else (a zero wrench) the
    largest f_max, else 1 N; always 1 N for objectives not in :data:`HOMOGENEOUS`. Each is
    rounded to a power of two and kept at 1 inside :data:`LENGTH_BAND` / :data:`FORCE_BAND`.
    """
    size, length = grasp.derived("length exponent", _length_exponent)
    force = 0
    if objective in HOMOGENEOUS:
        # The common case in plain floats; squares that overflow or underflow fall outside
        # the band and take the exact path.
        f0, f1, f2, t0, t1, t2 = wrench.tolist()
        magnitude = (
            math.sqrt(f0 * f0 + f1 * f1 + f2 * f2) + math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) / size
        )
        if not _FORCE_LOW <= magnitude < _FORCE_HIGH:
            magnitude = norm(wrench[:3]) + norm(wrench[3:]) / size
            if magnitude == 0.0:
                limits = [c.f_max for c in grasp.contacts if c.f_max is not None]
                magnitude = max(limits) if limits else 1.0
            if not _FORCE_LOW <= magnitude < _FORCE_HIGH:
                force = _exponent(magnitude)
    if force == 0 and length == 0:
        return None
    return _scaling(length, force)


@lru_cache(maxsize=256)
def _scaling(length: int, force: int) -> Scaling:
    """The :class:`Scaling` of 2^length m and 2^force N, one object per pair."""
    return Scaling(math.ldexp(1.0, length), math.ldexp(1.0, force))
