"""The result of a sampler run: estimates with their errors, costs and the trace."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rigidpts.errors import ParameterError
from rigidpts.sampling.diagnostics import Estimate

__all__ = ["SampleResult"]

_ESTIMATE_FIELDS = tuple(f.name for f in fields(Estimate))


@dataclass
class SampleResult:
    """Estimates of one run with their errors and costs (see :meth:`to_dict`)."""

    method: str
    nullity: int
    n_contacts: int
    estimates: dict[str, Estimate]
    samples: int
    pilot_samples: int
    seconds: float
    setup_seconds: float
    trace: list[tuple[float, float, float]]
    converged: bool
    reliable: bool
    burn_in: int
    block_len: int
    chains: int
    acceptance: float | None = None
    rounding_spread: float | None = None
    exact: bool = False
    polytope: dict = field(default_factory=dict)
    forces_mean: NDArray[np.float64] | None = None
    forces_se: NDArray[np.float64] | None = None
    requested_method: str | None = None
    bias: str = "flat"
    steps: int = 0
    """Main-run steps per chain (every chain takes the same number): ``steps=`` replays."""
    partial: bool = False
    """The run was stopped early by :attr:`Sampler.stop` (e.g. a signal)."""
    extended: bool = False
    """The run went on past its budget to reach a reliable error (a sweep's ``q0``)."""
    setup_estimate: float | None = None
    """Seconds the set-up cost model estimated before the set-up
    (:func:`~rigidpts.sampling.budget.estimate_setup`; None for a prepared polytope)."""
    tied: int = 0
    """Sticking contacts of a frictional region sampled as sliding, their reference within
    the packing's precision of the cone (:func:`~rigidpts.sampling.lift.coulomb_lift`)."""

    @property
    def sampling_seconds(self) -> float:
        """Seconds of sampling (burn-in included): ``seconds - setup_seconds``."""
        return max(self.seconds - self.setup_seconds, 0.0)

    def __repr__(self) -> str:
        how = "exact" if self.exact else f"{self.samples} samples"
        flags = "".join(f", {w}" for w, on in (("unreliable", not self.reliable),
                                                ("partial", self.partial),
                                                ("extended", self.extended)) if on)
        return (f"SampleResult(method={self.method!r}, dn={self.nullity}, n={self.n_contacts},"
                f" C={self.C.mean:.6g} +- {self.C.se:.2g}, {how}, chains={self.chains}"
                f"{flags}, {self.seconds:.3g} s)")

    def column(self, name: str) -> NDArray:
        """One column of :meth:`to_frame` as an array, one value per observable (in the order
        of ``estimates``): ``"observable"`` or a field of
        :class:`~rigidpts.sampling.diagnostics.Estimate` (``mean``, ``se``, ``ess``, ...).

        Raises
        ------
        ParameterError
            An unknown column.
        """
        if name == "observable":
            return np.array(list(self.estimates))
        if name not in _ESTIMATE_FIELDS:
            raise ParameterError(f"no column {name!r}; the columns are observable,"
                                 f" {', '.join(_ESTIMATE_FIELDS)}")
        return np.array([getattr(e, name) for e in self.estimates.values()])

    def to_frame(self):
        """The estimates as a ``pandas.DataFrame``: one row per observable (``C``, ``eta``,
        ``eta2``, ``mean_force``), the columns ``observable`` and the
        :class:`~rigidpts.sampling.diagnostics.Estimate` fields."""
        import pandas as pd

        names = ("observable", *_ESTIMATE_FIELDS)
        return pd.DataFrame({n: self.column(n) for n in names}, columns=list(names))

    @property
    def C(self) -> Estimate:
        """The correlation function ``C = f0^ . f^``."""
        return self.estimates["C"]

    @property
    def eta(self) -> Estimate:
        """``eta = |f - f0|``."""
        return self.estimates["eta"]

    @property
    def ess_per_second(self) -> float:
        """ESS of ``C`` over the total seconds (set-up included)."""
        if self.exact:
            return float("inf")
        return self.C.ess / self.seconds if self.seconds > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the ``rigidpts sample`` contract (plus extra keys)."""
        def short(e: Estimate) -> dict:
            return {"mean": e.mean, "se": e.se, "ess": e.ess, "se_batch": e.se_batch,
                    "tau": e.tau, "rhat": e.rhat, "sd": e.sd}
        out = {
            "nullity": self.nullity,
            "method": self.method,
            "method_requested": self.requested_method or self.method,
            "bias": self.bias,
            "C": short(self.C),
            "eta": short(self.eta),
            "rhat": self.C.rhat,
            "samples": self.samples,
            "seconds": self.seconds,
            "ess_per_second": self.ess_per_second,
            "trace": [list(t) for t in self.trace],
            "eta2": short(self.estimates["eta2"]),
            "mean_force": short(self.estimates["mean_force"]),
            "setup_seconds": self.setup_seconds,
            "sampling_seconds": self.sampling_seconds,
            "setup_estimate_seconds": self.setup_estimate,
            "pilot_samples": self.pilot_samples,
            "chains": self.chains,
            "converged": self.converged,
            "reliable": self.reliable,
            "burn_in": self.burn_in,
            "block_len": self.block_len,
            "acceptance": self.acceptance,
            "rounding_spread": self.rounding_spread,
            "exact": self.exact,
            "n_contacts": self.n_contacts,
            "polytope": self.polytope,
            "steps": self.steps,
            "partial": self.partial,
        }
        if self.forces_mean is not None:
            out["forces"] = {"mean": self.forces_mean.tolist(), "se": self.forces_se.tolist()}
        return out
