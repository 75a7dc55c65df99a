"""The outcome of an energy minimisation, for every grain kind.

:func:`rigidpts.generate.minimize` (one FIRE for disks, spheres and ellipses) returns it;
the result type sits below the minimiser, for its callers to import alone.
"""

from __future__ import annotations

from dataclasses import dataclass

from rigidpts.packing.model import Packing

__all__ = ["MinimizeResult"]


@dataclass(frozen=True, eq=False)
class MinimizeResult:
    """Outcome of :func:`~rigidpts.generate.minimize`, any grain kind.

    Attributes
    ----------
    packing : Packing
        The minimised state (best residual seen), metadata updated with ``residual``.
    steps : int
        FIRE steps taken, the rattler relaxation included.
    residual : float
        ``ContactNetwork.from_packing(packing).residual``.
    energy : float
        Total energy of ``packing``.
    seconds : float
        Wall time.
    converged : bool
        ``residual <= tol``, or the energy fell to ``energy_floor`` (nothing overlaps: an
        unjammed state is trivially in equilibrium).
    status : str
        ``"converged"`` (``residual <= tol``), ``"zero_energy"``, ``"floor"`` (above
        ``tol`` but within 3x of the float64 round-off floor, the best representable
        state), ``"stagnated"`` (FIRE stalled elsewhere and Newton could not finish) or
        ``"max_steps"``.
    newton_steps : int
        Accepted Newton steps.
    """

    packing: Packing
    steps: int
    residual: float
    energy: float
    seconds: float
    converged: bool
    status: str
    newton_steps: int = 0

    @property
    def zero_energy(self) -> bool:
        """True if the energy fell below the floor: the state is unjammed."""
        return self.status == "zero_energy"
