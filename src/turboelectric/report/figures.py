"""Figures of the report. Each function takes plain arrays and returns a matplotlib Figure;
no physics happens here."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from turboelectric.maps.lookup import stall_line


# Figures made as Figure objects that belong to no backend (savefig draws them with Agg):
# importing the report, which every study does, leaves a notebook's backend as it is, and a
# figure is freed with its last reference (pyplot would keep it until closed).
def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kwargs):
    """(figure, axes) as `matplotlib.pyplot.subplots` gives them, on a backend-free Figure."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def new_figure(figsize=None) -> Figure:
    """An empty backend-free Figure."""
    return Figure(figsize=figsize)


def compressor_map_with_points(cmap, scalars, Wc_points, PR_points, color, color_label, title):
    """Scaled map (speed lines, surge line) with operating points coloured by `color`."""
    fig, ax = subplots(figsize=(6.0, 4.5))
    s_Wc, s_PR = float(scalars.s_Wc), float(scalars.s_PR)
    # The speed lines as tabulated (a map lookup here compiled a program per map, about
    # a second each); the surge line too when its R-line is a tabulated one.
    Wc, PR, Rline = np.asarray(cmap.Wc), np.asarray(cmap.PR), np.asarray(cmap.Rline)
    for wc, pr in zip(Wc, PR, strict=True):
        ax.plot(wc * s_Wc, (pr - 1) * s_PR + 1, color="0.7", lw=0.8)
    on_node = np.flatnonzero(Rline == float(cmap.Rline_stall))
    wc_s, pr_s = (Wc[:, on_node[0]], PR[:, on_node[0]]) if on_node.size else stall_line(cmap)
    ax.plot(np.asarray(wc_s) * s_Wc, (np.asarray(pr_s) - 1) * s_PR + 1, color="tab:red", lw=1.5, label="surge line")
    sc = ax.scatter(Wc_points, PR_points, c=color, s=9, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label=color_label)
    ax.set_xlabel("corrected flow Wc [kg/s]")
    ax.set_ylabel("pressure ratio PR [-]")
    ax.set_title(title)
    ax.legend(loc="upper left")
    lo_w, hi_w = np.min(Wc_points), np.max(Wc_points)
    lo_p, hi_p = np.min(PR_points), np.max(PR_points)
    ax.set_xlim(lo_w - 0.25 * (hi_w - lo_w), hi_w + 0.25 * (hi_w - lo_w))
    ax.set_ylim(max(1.0, lo_p - 0.25 * (hi_p - lo_p)), hi_p + 0.35 * (hi_p - lo_p))
    fig.tight_layout()
    return fig


def envelope_conditions(alt_ft, mach, value, label, title):
    fig, ax = subplots(figsize=(6.0, 4.2))
    sc = ax.scatter(mach, alt_ft, c=value, s=40, cmap="viridis")
    fig.colorbar(sc, ax=ax, label=label)
    ax.set_xlabel("Mach [-]")
    ax.set_ylabel("altitude [ft]")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def lines(x, ys: dict, xlabel, ylabel, title):
    fig, ax = subplots(figsize=(6.0, 4.2))
    for name, y in ys.items():
        ax.plot(x, y, marker="o", ms=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    fig.savefig(path, dpi=110)
