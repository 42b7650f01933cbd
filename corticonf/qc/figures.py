"""QC figures as PNG bytes (matplotlib, Agg backend: no display needed).

Every function returns the PNG as ``bytes`` so the HTML pages can embed it (base64) and the
workflow can also save it as a file for Snakemake's ``report()``.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from corticonf.qc import render


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def to_png(fig, dpi: int = 100) -> bytes:
    """Serialise a matplotlib figure to PNG bytes and close it."""
    plt = _pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    plt.close(fig)
    return buf.getvalue()


def multiview_figure(
    views: Mapping[str, np.ndarray],
    title: str = "",
    colorbar: tuple | None = None,
    legend: Sequence[tuple[str, tuple]] | None = None,
) -> bytes:
    """Lay out rendered views in one row, to scale, with an optional colour bar or legend.

    Parameters
    ----------
    views : mapping view name -> (h, w, 4) RGBA image from :func:`render.render_views`
    title : str
    colorbar : (cmap, vmin, vmax, label), optional
    legend : list of (label, rgb), optional
    """
    if not views:
        raise ValueError("no views to lay out")
    plt = _pyplot()
    widths = [im.shape[1] for im in views.values()]
    height = max(im.shape[0] for im in views.values())
    extra = 1.6 if legend else (0.9 if colorbar else 0.0)
    dpi = 100
    fig_w = sum(widths) / dpi + 0.2 * len(widths) + extra
    fig_h = height / dpi + 0.55
    fig = plt.figure(figsize=(fig_w, fig_h), dpi=dpi)
    left = 0.1 / fig_w
    # the views are already rendered to scale: paste them as figure images (no axes, no ticks:
    # axes cost most of a figure's drawing time on a many-figure QC page)
    for (name, im), w in zip(views.items(), widths, strict=True):
        x0 = left * fig_w * dpi
        y0 = 0.05 * dpi + (height - im.shape[0])
        fig.figimage(im, xo=int(round(x0)), yo=int(round(y0)), origin="upper", zorder=1)
        fig.text(
            left + 0.5 * w / dpi / fig_w,
            (0.05 + height / dpi + 0.04) / fig_h,
            name,
            ha="center",
            va="bottom",
            fontsize=9,
        )
        left += (w / dpi + 0.2) / fig_w
    if colorbar:
        import matplotlib as mpl

        cmap, vmin, vmax, label = colorbar
        cax = fig.add_axes(
            [left + 0.05 / fig_w, 0.2 / fig_h, 0.15 / fig_w, 0.6 * height / dpi / fig_h]
        )
        sm = mpl.cm.ScalarMappable(norm=mpl.colors.Normalize(vmin, vmax), cmap=cmap)
        cb = fig.colorbar(sm, cax=cax)
        cb.set_label(label, fontsize=8)
        cb.ax.tick_params(labelsize=7)
    if legend:
        from matplotlib.patches import Patch

        handles = [Patch(color=c, label=lab) for lab, c in legend]
        fig.legend(
            handles=handles,
            loc="center left",
            bbox_to_anchor=(left, 0.5),
            fontsize=8,
            frameon=False,
        )
    if title:
        fig.suptitle(title, fontsize=10, y=1.0 - 0.05 / fig_h, va="top")
    return to_png(fig, dpi=dpi)


def param_domain_figure(
    uv: np.ndarray,
    chart: np.ndarray,
    F: np.ndarray,
    fields: Sequence[tuple[str, np.ndarray, dict]],
    pixels: int = 240,
) -> bytes:
    """Parameter-domain images: one row per chart, one column per per-vertex field.

    Each chart's (u, v) triangulation (faces whose three corners lie in that chart) is
    rasterised with :func:`render.rasterize` and the fields interpolated linearly per pixel:
    the picture the chart grid samples.

    Parameters
    ----------
    uv : (n, 2) float
    chart : (n,) int
        -1 for vertices outside the parametrized part.
    F : (m, 3) int
    fields : list of (title, values (n,), options)
        ``options``: ``cmap``, ``log`` (bool: colour by log10), ``vmin``, ``vmax``, ``label``.
    pixels : int
        Image size per panel.
    """
    plt = _pyplot()
    uv = np.asarray(uv, float)
    chart = np.asarray(chart, np.int64)
    F = np.asarray(F, np.int64)
    if uv.shape != (len(chart), 2):
        raise ValueError(f"uv must be (n, 2) matching chart {chart.shape}, got {uv.shape}")
    if not fields:
        raise ValueError("no fields to draw")
    charts = np.unique(chart[chart >= 0])
    nr, nc = max(len(charts), 1), len(fields)
    fig, axes = plt.subplots(nr, nc, figsize=(3.4 * nc, 3.0 * nr), squeeze=False)
    fig.subplots_adjust(left=0.06, right=0.95, bottom=0.08, top=0.92, wspace=0.5, hspace=0.35)
    P = np.column_stack([uv, np.zeros(len(uv))])
    for r, c in enumerate(charts):
        Fc = F[(chart[F] == c).all(axis=1)]
        if len(Fc) == 0:
            for ax in axes[r]:
                ax.text(0.5, 0.5, f"chart {c}: no faces", ha="center", transform=ax.transAxes)
                ax.axis("off")
            continue
        used = np.unique(Fc)
        bounds = render.fit_bounds(uv[used, 0], uv[used, 1], pixels, pixels)
        ras = render.rasterize(
            P,
            Fc,
            np.array([0.0, 0.0, -1.0]),
            np.array([0.0, 1.0, 0.0]),
            pixels,
            pixels,
            bounds=bounds,
            cull=False,
        )
        for k, (title, values, opt) in enumerate(fields):
            ax = axes[r, k]
            v = np.asarray(values, float)
            label = opt.get("label", "")
            if opt.get("log"):
                v = np.log10(np.maximum(v, 1e-30))
                label = f"log10 {label}".strip()
            cmap = opt.get("cmap", "viridis")
            vmin, vmax = render.color_limits(v[used], cmap, opt.get("vmin"), opt.get("vmax"))
            img = render.interpolate(ras, Fc, v)
            im = ax.imshow(
                img,
                extent=bounds,
                origin="upper",
                cmap=cmap,
                vmin=vmin,
                vmax=vmax,
                interpolation="nearest",
            )
            ax.set_title(f"chart {c}: {title}", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.set_xlabel("u", fontsize=8)
            ax.set_ylabel("v", fontsize=8)
            cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
            cb.set_label(label, fontsize=8)
            cb.ax.tick_params(labelsize=7)
    return to_png(fig)


def histogram_figure(
    values: np.ndarray, xlabel: str, title: str, bins: int = 60, mark: float | None = None
) -> bytes:
    """Histogram of ``values`` with its mean and SD in the legend (and an optional threshold)."""
    plt = _pyplot()
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    if values.size:
        counts, edges = np.histogram(values, bins=bins)
        ax.stairs(counts, edges, fill=True, color="#3b6ea8", alpha=0.85)
        ax.axvline(
            values.mean(),
            color="k",
            ls="--",
            lw=1,
            label=f"mean {values.mean():.3g}, SD {values.std():.3g}, n={values.size}",
        )
    if mark is not None:
        ax.axvline(mark, color="#c0392b", lw=1, label=f"target {mark:g}")
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel("count", fontsize=9)
    ax.set_title(title, fontsize=10)
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.8)
    ax.legend(fontsize=8)
    ax.tick_params(labelsize=8)
    fig.tight_layout()
    return to_png(fig)


def energy_figure(curves: Mapping[str, np.ndarray], title: str = "energy") -> bytes:
    """One panel per model: energy against iteration (each in its own units)."""
    plt = _pyplot()
    if not curves:
        raise ValueError("no energy curves")
    n = len(curves)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.0), squeeze=False)
    for ax, (name, e) in zip(axes[0], curves.items(), strict=True):
        e = np.asarray(e, float)
        ax.plot(np.arange(len(e)), e, color="#3b6ea8", lw=1.3)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("iteration", fontsize=8)
        ax.set_ylabel("energy", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return to_png(fig)
