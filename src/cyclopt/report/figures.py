"""Static figures for papers: PNG and SVG with matplotlib (Agg backend, imported lazily).

:func:`write_figures` writes, for what the results hold:

- ``tables.{png,svg}``: task-space reached (%) and workspace area (cm²),
  standard vs optimised per instrument × case, with the seed's values as marks;
- ``baseline.{png,svg}``: the §II-C dexterous volumes, ours and the seed's;
- ``cross_sections.{png,svg}``: the workspace cross-sections in the task plane;
- ``tensions.{png,svg}``: tendon tensions along the task, with t_min and t_max;
- ``convergence.{png,svg}``: the optimiser's best value against evaluations.

Every file is written under a temporary name and renamed.

Examples
--------
>>> import tempfile
>>> from cyclopt.report.example import example_results
>>> paths = write_figures(example_results(0, cases=1, baseline=False, study=False), tempfile.mkdtemp())
>>> sorted(p.name for p in paths)[:2]
['convergence.png', 'convergence.svg']
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .schema import Results, validate_results

__all__ = ["write_figures", "figures_dir", "FIGURES_DIR"]

#: The static figures' folder inside a report's folder (`cyclopt run` and `cyclopt report` alike).
FIGURES_DIR = "figures"

STD, OPT, SEED = "#7f8c9a", "#1f6fb2", "#c0392b"
TENDON_COLOURS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000"]


def figures_dir(report_dir: str | os.PathLike) -> Path:
    """Where the static figures of the report in ``report_dir`` go: ``report_dir/figures``."""
    return Path(report_dir) / FIGURES_DIR


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.spines.top": False, "axes.spines.right": False,
                         "svg.fonttype": "none", "figure.dpi": 100, "savefig.dpi": 200})
    return plt


def _save(fig, out: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        path = out / f"{stem}.{ext}"
        with atomic_path(path, suffix=f".{ext}") as tmp:
            fig.savefig(tmp, format=ext, bbox_inches="tight")
        paths.append(path)
    return paths


def _nan(values) -> np.ndarray:
    return np.array([[np.nan if x is None else x for x in row] for row in values], dtype=float) \
        if values and isinstance(values[0], (list, tuple)) else np.array([np.nan if x is None else x for x in values],
                                                                         dtype=float)


def _fig_tables(plt, res: Results):
    labels = [f"{c.instrument}\n{c.case.replace(' curvature, ', chr(10))}" for c in res.cases]
    x = np.arange(len(res.cases))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for ax, attr, seed, title in ((axes[0], "task_coverage_pct", "seed_coverage_pct", "task-space reached (%)"),
                                  (axes[1], "area_cm2", "seed_area_cm2", "workspace area (cm²)")):
        for k, (lab, col) in enumerate((("standard", STD), ("optimised", OPT))):
            vals = [getattr(getattr(c, lab), attr) for c in res.cases]
            ax.bar(x + (k - 0.5) * 0.38, vals, 0.36, color=col, label=lab)
            seeds = [getattr(getattr(c, lab), seed) for c in res.cases]
            if any(v is not None for v in seeds):
                ax.plot(x + (k - 0.5) * 0.38, _nan(seeds), ls="none", marker="_" if k == 0 else "D", ms=12 if k == 0 else 5,
                        mew=2, color=SEED, mfc="none", label=f"seed, {lab}")
        ax.set_xticks(x, labels, fontsize=7.5)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylim(0, 105)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside upper center", ncols=4, frameon=False, fontsize=8)
    return fig


def _fig_baseline(plt, res: Results):
    b = res.baseline
    assert b is not None  # drawn only when the results have a baseline (see write_figures)
    fig, ax = plt.subplots(figsize=(4.2, 3.2), constrained_layout=True)
    x = np.arange(2)
    ours = [b.standard.dexterous_volume_cm3, b.optimised.dexterous_volume_cm3]
    seed = [b.seed_standard_volume_cm3, b.seed_optimised_volume_cm3]
    r1 = ax.bar(x - 0.19, ours, 0.36, color=[STD, OPT], label="ours")
    ax.bar_label(r1, fmt="%.2f", fontsize=8)
    if None not in seed:  # none when the study's baseline is its own set-up, not the seed's
        r2 = ax.bar(x + 0.19, seed, 0.36, color="none", edgecolor=SEED, lw=1.5, label="seed")
        ax.bar_label(r2, fmt="%.2f", fontsize=8, color=SEED)
    ax.set_xticks(x, ["standard", "optimised"])
    ax.set_ylabel("dexterous volume (cm³)")
    ax.legend(frameon=False)
    return fig


def _fig_cross_sections(plt, res: Results):
    cases = [c for c in res.cases if c.standard.cross_section or c.optimised.cross_section]
    if not cases:
        return None
    fig, axes = plt.subplots(2, len(cases), figsize=(2.3 * len(cases) + 0.4, 4.9), squeeze=False, constrained_layout=True)
    for j, c in enumerate(cases):
        for i, (lab, dr, col) in enumerate((("standard", c.standard, STD), ("optimised", c.optimised, OPT))):
            ax = axes[i, j]
            ax.set_aspect("equal")
            r = dr.to_design().scaffold.radius * 1e3
            ax.add_patch(plt.Circle((0, 0), r, fill=False, color="#555", lw=1))
            if dr.cross_section is not None:
                cs = dr.cross_section
                y, z = np.asarray(cs.y_m) * 1e3, np.asarray(cs.z_m) * 1e3
                m = np.asarray(cs.mask, dtype=float)
                ax.contourf(y, z, m, levels=[0.5, 1.5], colors=[col], alpha=0.6)
            if c.task is not None and c.task.n:
                P = np.asarray(c.task.positions_m) * 1e3
                ax.plot(P[:, 1], P[:, 2], ".", ms=2, color=SEED)
            ax.set_xlim(-r * 1.05, r * 1.05)
            ax.set_ylim(-r * 1.05, r * 1.05)
            ax.set_title(f"{c.instrument}, {c.case}\n{lab}: {dr.area_cm2:.2f} cm²" if i == 0 else
                         f"{lab}: {dr.area_cm2:.2f} cm²", fontsize=8)
            if j == 0:
                ax.set_ylabel("z (mm)")
            if i == 1:
                ax.set_xlabel("y (mm)")
    return fig


def _fig_tensions(plt, res: Results):
    cases = [c for c in res.cases if c.task is not None and (c.standard.tensions_n or c.optimised.tensions_n)]
    if not cases:
        return None
    fig, axes = plt.subplots(len(cases), 2, figsize=(9, 1.9 * len(cases) + 0.5), squeeze=False, sharex="row",
                             constrained_layout=True)
    for i, c in enumerate(cases):
        task = c.task
        assert task is not None  # filtered above
        t = np.asarray(task.times_s) if task.times_s is not None else np.arange(task.n)
        for j, (lab, dr) in enumerate((("standard", c.standard), ("optimised", c.optimised))):
            ax = axes[i, j]
            d = dr.to_design()
            if dr.tensions_n is not None:
                T = _nan(dr.tensions_n)
                for k in range(T.shape[1]):
                    ax.plot(t, T[:, k], lw=1, color=TENDON_COLOURS[k % len(TENDON_COLOURS)], label=f"tendon {k + 1}")
            for lim in (d.tension.min, d.tension.max):
                ax.axhline(lim, color=SEED, ls="--", lw=0.8)
            ax.set_ylim(0, d.tension.max * 1.08)
            ax.set_title(f"{c.instrument}, {c.case}: {lab}", fontsize=8)
            if j == 0:
                ax.set_ylabel("tension (N)")
            if i == len(cases) - 1:
                ax.set_xlabel("time (s)" if task.times_s is not None else "task sample")
    axes[0, 1].legend(frameon=False, fontsize=7, ncols=3, loc="upper right")
    return fig


def _fig_convergence(plt, res: Results):
    cases = [c for c in res.cases if c.optimised.history is not None]
    if not cases:
        return None
    fig, ax = plt.subplots(figsize=(6, 3.4), constrained_layout=True)
    for k, c in enumerate(cases):
        h = c.optimised.history
        assert h is not None  # filtered above
        ax.step(h.nfev, h.best_f, where="post", lw=1.4, label=f"{c.instrument}, {c.case}",
                color=TENDON_COLOURS[k % len(TENDON_COLOURS)])
    ax.set_xlabel("evaluations")
    first = cases[0].optimised.history
    assert first is not None
    ax.set_ylabel(first.objective)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=7)
    return fig


def write_figures(results: Results | dict, out_dir: str | os.PathLike) -> list[Path]:
    """Write the static figures (PNG and SVG) the results allow.

    Parameters
    ----------
    results : Results or dict
    out_dir : path
        Created if missing.

    Returns
    -------
    list of Path
        The files written (``<name>.png`` and ``<name>.svg`` for each figure).
    """
    res = validate_results(results)
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    makers = [("tables", _fig_tables if res.cases else None), ("baseline", _fig_baseline if res.baseline else None),
              ("cross_sections", _fig_cross_sections), ("tensions", _fig_tensions), ("convergence", _fig_convergence)]
    for stem, maker in makers:
        if maker is None:
            continue
        fig = maker(plt, res)
        if fig is None:
            continue
        try:
            paths += _save(fig, out, stem)
        finally:
            plt.close(fig)
    return paths
