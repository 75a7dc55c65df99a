"""Figures of a study report, one per figure of the paper (PNG and PDF).

======================  =============================================================
file                    the paper's figure (LaTeX label)
======================  =============================================================
``r0_vs_pressure``      R0, R0_nom against P, fit, FSS inset (power_law_plots_w_insets)
``collapse``            collapses at nu - 0.04, nu, nu + 0.04, offset (Exp_comp)
``collapse_quality``    the collapse measure Q(nu), its minimum and interval (new)
``dn_scaling``          P^1/2 dn, P^1/2 dn_nom against R P^1/2, unwrapped regions (dn_data)
``gamma``               gamma = dn - dn_nom against R; its slope against P
                        (The-total-correction)
``dz``                  dz against P (new)
``eta_collapse``        P^1/2 eta_bar^2 against R P^1/2 with G(y) (scaling_of_eta_bar)
``correlation``         <<C(R)>>_g and C - q0 against R/R0 (C_rho_main_results)
``counting_model``      (1 + rank/n)/2 with true ranks and <<C(R)>>_g (C_model_results)
======================  =============================================================

Colours follow dphi (as in the paper: open symbols for dphi >= 0.01, filled below), with a
colour bar for dphi on every figure coloured by it; marker shapes follow N. A figure whose
data are not in the store is skipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rigidpts.scaling.collapse import Curve, scaled_curve
from rigidpts.scaling.fits import geometry_average, stretched_exponential

__all__ = ["write_figures"]

MARKERS = "osD^v<>ph*"


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # files only; never a window
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, outdir: Path, name: str) -> list[Path]:
    paths = [outdir / f"{name}.png", outdir / f"{name}.pdf"]
    fig.tight_layout()
    for p in paths:
        fig.savefig(p, dpi=130)
    _plt().close(fig)
    return paths


def _dphi_norm(dphis: np.ndarray) -> tuple[Any, Any]:
    import matplotlib as mpl

    d = np.asarray(dphis, float)
    norm = mpl.colors.LogNorm(vmin=max(d.min(), 1e-6), vmax=max(d.max(), 2e-6))
    return norm, mpl.colormaps["viridis"]


def _dphi_colorbar(fig: Any, ax: Any, dphis: np.ndarray) -> Any:
    """The colour legend of dphi (the colours of :func:`_dphi_style`), beside ``ax``."""
    import matplotlib as mpl

    norm, cmap = _dphi_norm(dphis)
    bar = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.02)
    bar.set_label(r"$\delta\phi$ (open symbols: $\delta\phi \geq 0.01$)", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return bar


def _dphi_style(dphis: np.ndarray):
    norm, cmap = _dphi_norm(dphis)

    def style(dphi: float) -> dict[str, Any]:
        c = cmap(norm(dphi))
        return {"color": c, "markerfacecolor": "none" if dphi >= 0.01 - 1e-12 else c,
                "markeredgecolor": c}
    return style


def _ns(an: Any) -> list[int]:
    return sorted(k[1] for k in an.fits if isinstance(k, tuple) and k[0] == "nu")


def fig_r0(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, name, col in ((axes[0], "nu", "R0"), (axes[1], "nu_nominal", "R0_nominal")):
        for k, n in enumerate(_ns(an)):
            f = an.fits[(name, n)]
            ax.loglog(f.x, f.y, MARKERS[k % len(MARKERS)], mfc="none", label=f"N = {n}")
            ax.loglog(f.x[~f.points], f.y[~f.points], "x", color="grey", ms=4)
        f = an.fits[(name, an.headline_n)]
        if np.isfinite(f.value):
            xs = np.logspace(np.log10(np.nanmin(f.x)), np.log10(np.nanmax(f.x)), 50)
            ax.loglog(xs, np.exp(f.intercept) * xs ** -f.value, "k-",
                      label=f"fit N={an.headline_n}: {f.value:.3f} [{f.ci[0]:.3f}, "
                      f"{f.ci[1]:.3f}]")
            xm = np.exp(np.mean(np.log(f.x[f.points]))) if f.points.any() else xs[25]
            ym = np.exp(f.intercept) * xm ** -f.value
            for dn in (-0.04, 0.04):
                ax.loglog(xs, ym * (xs / xm) ** -(f.value + dn), "k--", lw=0.7)
        ax.set_xlabel(r"$\langle P\rangle_g$")
        ax.set_ylabel(r"$\langle R_0\rangle_g$" if col == "R0" else
                      r"$\langle R_0^{nom}\rangle_g$")
        ax.legend(fontsize=7, loc="lower left")
        if col in an.collapse and np.isfinite(an.collapse[col][0].nu):
            res, data = an.collapse[col]
            ins = ax.inset_axes([0.58, 0.58, 0.4, 0.4])
            for k, (L, P, R) in enumerate(data):
                X, Y = scaled_curve(Curve(L, geometry_average(P), geometry_average(R)),
                                    res.nu)
                ins.plot(np.exp(X), np.exp(Y), MARKERS[k % len(MARKERS)] + "-", ms=3,
                         mfc="none", lw=0.6)
            ins.set_xscale("log")
            ins.set_yscale("log")
            ins.set_title(rf"collapse $\nu$ = {res.nu:.3f}", fontsize=7)
            ins.tick_params(labelsize=6)
    return _save(fig, outdir, "r0_vs_pressure")


def fig_collapse(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, col in zip(axes, ("R0", "R0_nominal"), strict=True):
        if col not in an.collapse or not np.isfinite(an.collapse[col][0].nu):
            ax.set_axis_off()
            continue
        res, data = an.collapse[col]
        for shift, nu in enumerate((res.nu - 0.04, res.nu, res.nu + 0.04)):
            for k, (L, P, R) in enumerate(data):
                X, Y = scaled_curve(Curve(L, geometry_average(P), geometry_average(R)), nu)
                ax.plot(np.exp(X) * 10.0 ** (2 * shift), np.exp(Y) * 10.0 ** shift,
                        MARKERS[k % len(MARKERS)] + "-", ms=3, mfc="none", lw=0.6,
                        color=f"C{k}", label=f"N = {int(round(L * L))}" if shift == 0 else None)
            ax.text(np.exp(X[-1]) * 10.0 ** (2 * shift) if len(X) else 1,
                    10.0 ** shift, rf"$\nu$={nu:.2f}", fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$M^{1/2\nu}\langle P\rangle_g$ (offset)")
        ax.set_ylabel(r"$\langle R_0\rangle_g / M^{1/2}$ (offset)" if col == "R0" else
                      r"$\langle R_0^{nom}\rangle_g / M^{1/2}$ (offset)")
        ax.legend(fontsize=7)
    return _save(fig, outdir, "collapse")


def fig_quality(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for k, (col, label) in enumerate((("R0", r"$R_0$"), ("R0_nominal", r"$R_0^{nom}$"))):
        if col not in an.collapse:
            continue
        res, _ = an.collapse[col]
        ax.semilogy(res.nus, res.quality, "-", color=f"C{k}", label=label)
        ax.axvline(res.nu, color=f"C{k}", lw=0.8)
        if np.isfinite(res.ci[0]):
            ax.axvspan(*res.ci, color=f"C{k}", alpha=0.15)
    ax.set_xlabel(r"trial $\nu$")
    ax.set_ylabel(r"collapse measure $Q(\nu)$")
    ax.legend()
    return _save(fig, outdir, "collapse_quality")


def fig_dn(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    null = an.tables["nullity"]
    sub = null[(null["n"] == an.headline_n) & ~null["whole"] & ~null["wraps"]]
    per = sub.groupby(["dphi", "size"]).agg(dn=("nullity", "mean"),
                                            dnn=("nominal_nullity", "mean"),
                                            P=("pressure", "mean")).reset_index()
    style = _dphi_style(per["dphi"].to_numpy())
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, col, lab in ((axes[0], "dn", r"$P^{1/2}\delta n$"),
                         (axes[1], "dnn", r"$P^{1/2}\delta n_{nom}$")):
        for d, g in per.groupby("dphi"):
            y = g["size"] * np.sqrt(g["P"])
            ax.plot(y, np.sqrt(g["P"]) * g[col], "o", ms=3, **style(d))
        ax.set_xlabel(r"$R\,P^{1/2}$")
        ax.set_ylabel(lab)
    if "dn_nominal" in an.fits:
        a, b = an.fits["dn_nominal"]
        ys = np.linspace(0, float((per["size"] * np.sqrt(per["P"])).max()), 100)
        for ax in axes:
            ax.plot(ys, a * ys**2 - b * ys, "k--", lw=0.8,
                    label=rf"$a y^2 - b y$, a={a:.3g}, b={b:.3g}")
        axes[1].legend(fontsize=7)
    _dphi_colorbar(fig, axes[1], per["dphi"].to_numpy())
    fig.suptitle(f"N = {an.headline_n}", fontsize=9)
    return _save(fig, outdir, "dn_scaling")


def fig_gamma(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    g = an.gamma.get(an.headline_n)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    style = _dphi_style(g["dphis"])
    mean = geometry_average(g["gamma"])
    for k, d in enumerate(g["dphis"]):
        axes[0].plot(g["sizes"], mean[k], "o-", ms=3, lw=0.6, **style(d))
    axes[0].set_xlabel("R")
    axes[0].set_ylabel(r"$\langle\gamma\rangle_g = \langle\delta n - \delta n_{nom}\rangle_g$")
    f = an.fits.get(("mu", an.headline_n))
    if f is not None:
        for k, d in enumerate(g["dphis"]):
            axes[1].loglog(f.x[k], f.y[k], "o", **style(d))
        if np.isfinite(f.value):
            xs = np.logspace(np.log10(np.nanmin(f.x)), np.log10(np.nanmax(f.x)), 20)
            axes[1].loglog(xs, np.exp(f.intercept) * xs ** -f.value, "k-",
                           label=rf"$\mu$ = {f.value:.3f} [{f.ci[0]:.3f}, {f.ci[1]:.3f}]")
            axes[1].legend(fontsize=7)
    axes[1].set_xlabel(r"$\langle P\rangle_g$")
    axes[1].set_ylabel(r"slope of $\langle\gamma\rangle_g$ in R")
    _dphi_colorbar(fig, axes[1], g["dphis"])
    fig.suptitle(f"N = {an.headline_n}", fontsize=9)
    return _save(fig, outdir, "gamma")


def fig_dz(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    fits = sorted((k[1], f) for k, f in an.fits.items() if isinstance(k, tuple) and k[0] == "dz")
    for k, (n, f) in enumerate(fits):
        ax.loglog(f.x, f.y, MARKERS[k % len(MARKERS)], mfc="none",
                  label=f"N = {n}: {f.value:.3f} [{f.ci[0]:.3f}, {f.ci[1]:.3f}]")
        xs = np.logspace(np.log10(np.nanmin(f.x)), np.log10(np.nanmax(f.x)), 20)
        ax.loglog(xs, np.exp(f.intercept) * xs**f.value, "-", lw=0.6, color=f"C{k}")
    ax.set_xlabel(r"$\langle P\rangle_g$")
    ax.set_ylabel(r"$\langle\delta z\rangle_g$")
    ax.legend(fontsize=7)
    return _save(fig, outdir, "dz")


def fig_eta(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    n, c = next(iter(an.correlation.items()))
    fig, ax = plt.subplots(figsize=(5.5, 4))
    style = _dphi_style(c["dphis"])
    P = geometry_average(c["P"])
    sub = np.isfinite(c["keys"])
    sizes = c["sizes"][sub]
    E = geometry_average(c["eta_bar2"])[:, sub]
    for k, d in enumerate(c["dphis"]):
        ax.plot(sizes * np.sqrt(P[k]), np.sqrt(P[k]) * E[k], "o", ms=3, **style(d))
    f = an.fits.get("G")
    if f is not None and np.isfinite(f.G0):
        ys = np.linspace(max(np.nanmin(sizes) * np.sqrt(np.nanmin(P)), 1e-6),
                         np.nanmax(sizes) * np.sqrt(np.nanmax(P)), 200)
        ax.plot(ys, stretched_exponential(ys, f.G0, f.b, f.alpha), "k-",
                label=rf"$G_0$={f.G0:.3g}, b={f.b:.3g}, $\alpha$={f.alpha:.3g}")
        ax.legend(fontsize=7)
    if np.any(np.sqrt(P)[:, None] * E > 0):
        ax.set_yscale("log")
    ax.set_xlabel(r"$R\,\langle P\rangle_g^{1/2}$")
    ax.set_ylabel(r"$\langle P\rangle_g^{1/2}\langle\bar\eta^2\rangle_g$ (sub-regions)")
    ax.set_title(f"N = {n}", fontsize=9)
    _dphi_colorbar(fig, ax, c["dphis"])
    return _save(fig, outdir, "eta_collapse")


def _r0_of(an: Any, n: int, dphi: float) -> float:
    if an.packing_avg is None:
        return float("nan")
    a = an.packing_avg
    sel = a[(a["n"] == n) & np.isclose(a["dphi"], dphi)]
    return float(sel["R0"].mean()) if len(sel) else float("nan")


def fig_correlation(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    n, c = next(iter(an.correlation.items()))
    C = geometry_average(c["C"])
    style = _dphi_style(c["dphis"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for k, d in enumerate(c["dphis"]):
        axes[0].plot(c["sizes"], C[k], "o-", ms=3, lw=0.6, **style(d))
        q0 = C[k, -1]
        r0 = _r0_of(an, n, d)
        if np.isfinite(r0):
            axes[1].plot(c["sizes"] / r0, C[k] - q0, "o-", ms=3, lw=0.6, **style(d))
    axes[0].set_xlabel("R")
    axes[0].set_ylabel(r"$\langle\langle C(R)\rangle\rangle_g$")
    axes[1].set_xlabel(r"$R / \langle R_0\rangle_g$")
    axes[1].set_ylabel(r"$\langle\langle C(R) - q_0\rangle\rangle_g$" +
                       ("" if c["whole"] else " (q0 at the largest R measured)"))
    _dphi_colorbar(fig, axes[1], c["dphis"])
    fig.suptitle(f"N = {n}", fontsize=9)
    return _save(fig, outdir, "correlation")


def fig_model(an: Any, outdir: Path) -> list[Path]:
    plt = _plt()
    # at the N that was sampled, when there is one: model and measurement side by side
    n = next((k for k in an.correlation if k in an.model), next(iter(an.model)))
    model = an.model[n]
    c = an.correlation.get(n)
    style = _dphi_style(model["dphi"].to_numpy())
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for d, g in model.groupby("dphi"):
        ax.plot(g["size"], g["C_model"], "-", lw=0.8, **style(d))
    if c is not None:
        C = geometry_average(c["C"])
        for k, d in enumerate(c["dphis"]):
            ax.plot(c["sizes"], C[k], "o", ms=3, **style(d))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("R")
    ax.set_ylabel(r"$(1 + \mathrm{rank}/n)/2$ (lines), $\langle\langle C\rangle\rangle_g$ (dots)")
    ax.set_title(f"N = {n}", fontsize=9)
    _dphi_colorbar(fig, ax, model["dphi"].to_numpy())
    return _save(fig, outdir, "counting_model")


def write_figures(an: Any, outdir: str | Path) -> list[Path]:
    """Every figure the analysis has data for, as PNG and PDF in ``outdir``."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    has_null = an.packing_avg is not None
    if has_null:
        paths += fig_r0(an, outdir)
        if an.collapse:
            paths += fig_collapse(an, outdir)
            paths += fig_quality(an, outdir)
        paths += fig_dn(an, outdir)
        if an.gamma.get(an.headline_n) is not None and an.gamma[an.headline_n]["sizes"].size:
            paths += fig_gamma(an, outdir)
    if any(isinstance(k, tuple) and k[0] == "dz" for k in an.fits):
        paths += fig_dz(an, outdir)
    if an.correlation:
        paths += fig_eta(an, outdir)
        paths += fig_correlation(an, outdir)
    if an.model:
        paths += fig_model(an, outdir)
    return paths
