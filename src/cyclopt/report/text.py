"""The results as terminal text: the seed's Tables I and II, the baseline, best known and what it takes.

:func:`format_tables` renders a :class:`cyclopt.report.schema.Results` (what ``cyclopt run`` and
``cyclopt optimise`` print after a run); it computes nothing with the model.
"""

from __future__ import annotations

from .flags import case_flag_lines
from .schema import Results

__all__ = ["format_tables"]


def format_tables(results: Results) -> str:
    """The seed's Tables I and II (and the baseline) as terminal text."""
    lines = []
    def cell(v, fmt):
        return "—" if v is None else format(v, fmt)

    if results.baseline is not None:
        b = results.baseline
        title = ("Baseline (seed §II-C)" if not b.differs_from_seed else
                 "Baseline, this study's own set-up (" + "; ".join(b.differs_from_seed) + "): not the seed's")
        lines += [
            f"{title}, dexterous workspace volume, cm³   [mock-up task: synthetic]",
            f"  {'':12}{'ours':>10}{'seed':>10}",
            f"  {'standard':12}{b.standard.dexterous_volume_cm3:>10.2f}{cell(b.seed_standard_volume_cm3, '.2f'):>10}",
            f"  {'optimised':12}{b.optimised.dexterous_volume_cm3:>10.2f}{cell(b.seed_optimised_volume_cm3, '.2f'):>10}",
            f"  {'ratio':12}{b.ratio:>10.2f}{cell(b.seed_ratio, '.2f'):>10}",
            "",
        ]

    task = results.meta.task_label or ("synthetic" if results.meta.synthetic else "recorded")

    for title, key, seed_key, fmt in (
        ("Table I: task-space reached, %", "task_coverage_pct", "seed_coverage_pct", ".1f"),
        ("Table II: workspace cross-section area, cm²", "area_cm2", "seed_area_cm2", ".2f"),
    ):
        lines.append(f"{title}   [task-space: {task}]")
        lines.append(f"  {'instrument':10} {'case':26}{'standard':>10}{'optimised':>11}{'seed std':>10}{'seed opt':>10}")
        for c in results.cases:
            fs, fo = ("!" if d.violations_mm else " " for d in (c.standard, c.optimised))
            fs = "*" if fs == " " and c.violating_standard is not None else fs  # refitted: lines below
            lines.append(
                f"  {c.instrument:10} {c.case:26}{getattr(c.standard, key):>9{fmt}}{fs}{getattr(c.optimised, key):>10{fmt}}"
                f"{fo}{cell(getattr(c.standard, seed_key), fmt):>10}{cell(getattr(c.optimised, seed_key), fmt):>10}"
            )
        lines.append("")
    lines += case_flag_lines(results.cases)
    lines.append("Seed columns: the seed's published values (Tables I-II, arXiv:1712.03720), measured on its "
                 "unpublished recording; '—' where it publishes none.")
    known = [(c, c.best_known) for c in results.cases if c.best_known]
    if known:
        lines += ["", f"Best known vs this run, % of the task-space reached   [task-space: {task}]",
                  f"  {'instrument':10} {'case':26}{'this run':>10}{'best known':>12}{'gap, pts':>10}  method, evaluations"]
        for c, bk in known:
            gap = bk["coverage_pct"] - c.optimised.task_coverage_pct
            lines.append(f"  {c.instrument:10} {c.case:26}{c.optimised.task_coverage_pct:>10.1f}{bk['coverage_pct']:>12.1f}"
                         f"{gap:>10.1f}  {bk.get('method', '?')}, {bk.get('evaluations_used', '?')}")
        lines.append("Best known: the best design of the long searches in bench/bestknown/ (python bench/bestknown.py); "
                     "a negative gap means this run found better.")
    takes = [(c, c.what_it_takes) for c in results.cases if c.what_it_takes]
    if takes:
        t0 = takes[0][1]
        lines += ["", f"What it takes to reach {t0['target_pct']:g} % (cyclopt explore, {t0['evals_per_lever']} "
                      f"evaluations × {t0['seeds']} start(s) per lever, bench/explore-results/; synthetic task)"]
        lines += [f"  {c.instrument:10} {c.case:26}{wt['answer']}" for c, wt in takes]
    return "\n".join(lines)
