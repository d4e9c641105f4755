"""Reference data shipped with the package: the seed's published numbers.

``seed.json`` holds every number the seed (Oude Vrielink, Pang et al.,
"Surgical task-space optimisation of the CYCLOPS robotic system",
arXiv:1712.03720) publishes for its case study: Tables I and II (% of the
task-space reached and dexterous cross-section area, standard vs optimised,
per instrument and case), the §II-C baseline volumes, the tension limits and
the load of its extreme pose. They were measured by the seed on its own,
unpublished ESD recording: facts to compare the *shape* of our results
against, never targets.

Examples
--------
>>> seed_case("right", "double curvature, 70 mm")["standard_pct"]
95.18
>>> seed_reference()["baseline_dexterous_volume_cm3"]["optimised"]
48.18
"""

from __future__ import annotations

import copy
import functools
import json
from importlib import resources

__all__ = ["SEED_LABEL", "seed_baseline", "seed_case", "seed_cases", "seed_reference"]

#: How every seed number is labelled where it is shown.
SEED_LABEL = "the seed's published value (measured on its unpublished recording)"

_CASE_KEYS = ("standard_pct", "standard_cm2", "optimised_pct", "optimised_cm2")


@functools.lru_cache(maxsize=1)
def _load() -> dict:
    text = resources.files(__package__).joinpath("seed.json").read_text(encoding="utf-8")
    data = json.loads(text)
    for instrument, cases in data["tables"].items():
        for case, row in cases.items():
            if case == "loads":
                continue
            missing = [k for k in _CASE_KEYS if k not in row]
            if missing:
                raise ValueError(f"cyclopt/reference/seed.json: tables.{instrument}.{case}: missing {missing}")
    return data


def seed_reference() -> dict:
    """The whole of ``seed.json`` (a copy: callers may modify it).

    Returns
    -------
    dict
        Keys ``citation``, ``source``, ``tension_N``, ``baseline_dexterous_volume_cm3``,
        ``tables`` (instrument → case name → ``standard_pct``, ``standard_cm2``,
        ``optimised_pct``, ``optimised_cm2``), ``extreme_pose_external_force_N``,
        ``task``, ``comparison_method``.
    """
    return copy.deepcopy(_load())


def seed_case(instrument: str, case: str) -> dict[str, float]:
    """The seed's Table I/II row of one instrument and case.

    Parameters
    ----------
    instrument : {"left", "right"}
    case : str
        ``"single curvature, 70 mm"``, ``"double curvature, 70 mm"`` or ``"double curvature, 60 mm"``.

    Returns
    -------
    dict
        ``standard_pct``, ``standard_cm2``, ``optimised_pct``, ``optimised_cm2``.

    Raises
    ------
    KeyError
        Naming the instrument or case the seed does not publish.
    """
    tables = _load()["tables"]
    if instrument not in tables:
        raise KeyError(f"the seed publishes no table for instrument {instrument!r} (it has {sorted(tables)})")
    cases = {k: v for k, v in tables[instrument].items() if k != "loads"}
    if case not in cases:
        raise KeyError(f"the seed publishes no case {case!r} for {instrument} (it has {sorted(cases)})")
    return dict(cases[case])


def seed_cases() -> dict[tuple[str, str], dict[str, float]]:
    """Every Table I/II row: ``(instrument, case) → seed_case(instrument, case)``."""
    return {(i, c): dict(v) for i, cases in _load()["tables"].items() for c, v in cases.items() if c != "loads"}


def seed_baseline() -> dict[str, float]:
    """The §II-C baseline: ``standard`` and ``optimised`` dexterous volume, cm³."""
    b = _load()["baseline_dexterous_volume_cm3"]
    return {"standard": float(b["standard"]), "optimised": float(b["optimised"])}
