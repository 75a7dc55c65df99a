"""Scaling analysis of ensemble studies: power-law fits with bootstrap intervals,
finite-size scaling collapse, and the report that sets every exponent beside the paper's.

- :mod:`rigidpts.scaling.fits`: straight lines, exponents of geometry averages, the
  stretched exponential ``G(y) = G0 exp(-(b/y)^alpha)``;
- :mod:`rigidpts.scaling.collapse`: the collapse measure ``Q(nu)`` and its minimum;
- :mod:`rigidpts.scaling.data`: store tables to ensemble arrays (R0, gamma, C(R));
- :mod:`rigidpts.scaling.report`: :func:`analyze` a store, the JSON / Markdown report;
- :mod:`rigidpts.scaling.figures`: the figures (PNG and PDF).
"""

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
from rigidpts.scaling.report import PAPER, Analysis, analyze, report_json, write_report

__all__ = [
    "PAPER",
    "Analysis",
    "CollapseResult",
    "Curve",
    "ExponentFit",
    "LinearFit",
    "StretchedFit",
    "analyze",
    "collapse_quality",
    "exponent_fit",
    "fss_exponent",
    "geometry_average",
    "linear_fit",
    "report_json",
    "stretched_exponential",
    "stretched_fit",
    "write_report",
]
