"""Scaling analysis of ensemble studies: power-law fits with bootstrap intervals,
finite-size scaling collapse, and the report that sets every exponent beside the paper's.

- :mod:`rigidpts.scaling.fits`: straight lines, exponents of geometry averages, the
  stretched exponential ``G(y) = G0 exp(-(b/y)^alpha)``;
- :mod:`rigidpts.scaling.collapse`: the collapse measure ``Q(nu)`` and its minimum;
- :mod:`rigidpts.scaling.data`: store tables to ensemble arrays (R0, gamma, C(R));
- :mod:`rigidpts.scaling.choices`: the analysis choices (R0 exact or grid, x-axis,
  averaging, saturation rule, window of mu) and the fits under them;
- :mod:`rigidpts.scaling.systematics`: the table of exponents under each choice;
- :mod:`rigidpts.scaling.corrections`: corrections to scaling of ``R0(P)``: local slopes,
  an additive offset, a correction exponent, a censored (Tobit) fit, AIC/BIC selection;
- :mod:`rigidpts.scaling.tails`: power law or stretched exponential for the tail of
  ``C(R) - q0``, by AIC, with the length ``xi`` and its bootstrap interval;
- :mod:`rigidpts.scaling.force_tails`: the tail of a contact-force distribution ``P(f)``,
  exponential, Gaussian or stretched, by maximum likelihood and AIC;
- :mod:`rigidpts.scaling.friction`: the report of a frictional study: nu per mu and N,
  q0 and C(R) against the target pressure;
- :mod:`rigidpts.scaling.report`: :func:`analyze` a store, the JSON / Markdown report;
- :mod:`rigidpts.scaling.figures`: the figures (PNG and PDF).
"""

from rigidpts.scaling.choices import BASELINE, PAPER_CHOICES, Choices
from rigidpts.scaling.collapse import CollapseResult, Curve, collapse_quality, fss_exponent
from rigidpts.scaling.fits import (
    ExponentFit,
    LinearFit,
    StretchedFit,
    exponent_fit,
    geometry_average,
    linear_fit,
    stretched_exponential,
    stretched_fit,
)
from rigidpts.scaling.force_tails import ForceTail, fit_force_tail
from rigidpts.scaling.report import PAPER, Analysis, analyze, report_json, write_report
from rigidpts.scaling.tails import TailComparison, TailFit, compare_tails, fit_tail

__all__ = [
    "BASELINE",
    "ForceTail",
    "fit_force_tail",
    "PAPER",
    "PAPER_CHOICES",
    "Choices",
    "Analysis",
    "CollapseResult",
    "Curve",
    "ExponentFit",
    "LinearFit",
    "StretchedFit",
    "TailComparison",
    "TailFit",
    "analyze",
    "compare_tails",
    "collapse_quality",
    "exponent_fit",
    "fit_tail",
    "fss_exponent",
    "geometry_average",
    "linear_fit",
    "report_json",
    "stretched_exponential",
    "stretched_fit",
    "write_report",
]
