"""Force network ensemble sampling: ``C(R)`` and ``eta(R)`` with honest error bars.

The ensemble of a region is the polytope ``{f >= 0 : A(R) f = b(R)}`` with the flat
measure, or a biased one (``bias="tilt:1"``, ``"gauss:B"``, ``"shear:B"``:
:mod:`rigidpts.sampling.bias`, docs/biased.md). :class:`Sampler` runs one of the walks
of the registry :mod:`rigidpts.sampling.engines` on it (``"billiard"``: the billiard walk,
flat, or the engine ``"hmc"``, reflective HMC, under a linear bias; ``"chr"``: coordinate
hit-and-run after rounding; ``"hit-and-run"``; ``"random-walk"``: the paper's method) and
reports every estimate with its standard error, ESS, split R-hat, run time and a trace of
error against time.
:func:`correlate` sweeps sizes, centres and packings for ``<<C(R)>>``, the connected
function, ``eta_bar^2`` and the counting model.
:func:`check_budget` validates every budget (``seconds``, ``steps``, ``target_se``) and
:mod:`rigidpts.sampling.budget` estimates the set-up cost so that a time budget is kept or
refused up front. See docs/sampling.md.

With friction the ensemble is ``{A f = b, |ft| <= mu fn}``: a polytope with general facets,
sampled by every walk in its slack coordinates (:mod:`rigidpts.sampling.lift`,
:meth:`Sampler.from_facets`; frictional regions through :meth:`Sampler.from_system`), with
its Coulomb facets in :mod:`rigidpts.sampling.facets` and the balanced network nearest to
measured forces in :mod:`rigidpts.sampling.balance`. See docs/friction.md.

Numba kernels compile on first use (cached on disk afterwards).
"""

from rigidpts.sampling.bias import Bias, BiasTerms, bias_terms, parse_bias
from rigidpts.sampling.budget import (
    Budget,
    BudgetWarning,
    ReliabilityWarning,
    SetupEstimate,
    check_budget,
    estimate_setup,
)
from rigidpts.sampling.correlation import CorrelationSweep, RegionSample, correlate
from rigidpts.sampling.diagnostics import Estimate
from rigidpts.sampling.polytope import Polytope, Rounding, prepare_polytope
from rigidpts.sampling.sampler import METHODS, Sampler, SampleResult

__all__ = [
    "METHODS",
    "Bias",
    "BiasTerms",
    "Budget",
    "BudgetWarning",
    "CorrelationSweep",
    "Estimate",
    "Polytope",
    "RegionSample",
    "ReliabilityWarning",
    "Rounding",
    "SampleResult",
    "Sampler",
    "SetupEstimate",
    "bias_terms",
    "check_budget",
    "correlate",
    "estimate_setup",
    "parse_bias",
    "prepare_polytope",
]
