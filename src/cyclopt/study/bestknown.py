"""The best-known designs of the case study (``bench/bestknown/``, issue 11).

``bench/bestknown.py`` searches each case long, with several methods and
seeds, and stores the best design it found with its coverage, area (or the
baseline's volume), method, seeds, budget and the command that reproduces it.
:func:`load_bestknown` reads its ``index.json`` for the report's and
``results.json``'s "best known" column.

Examples
--------
>>> import json, tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "index.json").write_text(json.dumps({"left/single curvature, 70 mm":
...     {"coverage_pct": 80.0, "area_cm2": 3.1, "method": "hybrid", "file": "left.json"}}))
>>> load_bestknown(d)["left/single curvature, 70 mm"]["coverage_pct"]
80.0
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .names import case_label

__all__ = ["load_bestknown", "load_spread", "bestknown_dir", "case_key", "task_tag", "best_known_for",
           "seed_spread_for", "what_it_takes_for"]

#: Keys every index entry carries.
REQUIRED = ("coverage_pct", "method")


#: The key of a case in the index: its label (:func:`cyclopt.study.names.case_label`).
case_key = case_label


#: The generation of the synthetic ESD recording a stored result was measured on (bumped when
#: ``cyclopt.data.synth`` changes what ``source = "synthetic-esd"`` generates; 1 = the legacy generator).
SYNTHETIC_ESD_GENERATION = 2


def task_tag(task) -> str:
    """A label of the task a stored bench result was measured on, compared before it is shown.

    ``task`` is a study configuration's ``[task]`` table (:class:`cyclopt.study.config.TaskConfig`).
    Only synthetic tasks are regenerable, so only they get a tag that can match a later run;
    a task from a file is tagged by its path and never matches a stored result measured elsewhere.

    >>> from cyclopt.study.config import TaskConfig
    >>> task_tag(TaskConfig())
    'synthetic-esd/2 seed 0'
    """
    if task.source == "synthetic-esd":
        tag = f"synthetic-esd/{SYNTHETIC_ESD_GENERATION} seed {task.seed}"
    elif task.source.startswith("synthetic"):
        tag = f"{task.source} seed {task.seed}"
    else:
        return f"{task.source}:{getattr(task, 'path', None) or getattr(task, 'motive', None)}"
    return tag if task.duration_s is None else f"{tag} duration {task.duration_s:g} s"


def load_spread(path: str | os.PathLike | None = None) -> dict[str, Any] | None:
    """``bench/spread-results.json`` (``python bench/spread.py``): the default pipeline's coverage at
    several optimiser seeds per case, with its ``task`` tag (:func:`task_tag`); None when absent."""
    p = Path(path) if path is not None else bestknown_dir().parent / "spread-results.json"
    if not p.exists():
        return None
    data = json.loads(p.read_text())
    if not isinstance(data, dict) or not isinstance(data.get("cases"), dict) or "task" not in data:
        raise ValueError(f"{p}: expected an object with 'task' and 'cases' (written by bench/spread.py)")
    return data


def bestknown_dir() -> Path:
    """``bench/bestknown`` of the source checkout this package was imported from."""
    return Path(__file__).resolve().parents[3] / "bench" / "bestknown"


def load_bestknown(path: str | os.PathLike | None = None, *, missing_ok: bool = False) -> dict[str, dict[str, Any]]:
    """The best-known entry of every case: ``{case_key: entry}``.

    Parameters
    ----------
    path : path, optional
        The folder holding ``index.json`` (or the file itself); default
        :func:`bestknown_dir`.
    missing_ok : bool
        Return ``{}`` when there is no index (a checkout without the bench results)
        instead of raising ``FileNotFoundError``.

    Returns
    -------
    dict
        Case key (:func:`case_key`) → entry with ``coverage_pct``, ``area_cm2``
        (cases) or ``volume_cm3`` (baseline), ``full_f``, ``method``, ``seed``,
        ``evaluations_used``, ``ratio_to_default``, ``command``, ``file`` and
        ``design_file`` (relative to the folder), ``synthetic``.

    Raises
    ------
    FileNotFoundError
        No index (unless ``missing_ok``).
    ValueError
        An entry lacks a required key; the message names the file and the case.
    """
    p = Path(path) if path is not None else bestknown_dir()
    index = p if p.suffix == ".json" else p / "index.json"
    if not index.exists():
        if missing_ok:
            return {}
        raise FileNotFoundError(f"{index}: no best-known index (run `python bench/bestknown.py`)")
    data = json.loads(index.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{index}: expected an object of case key → entry")
    for key, e in data.items():
        missing = [k for k in REQUIRED if not isinstance(e, dict) or k not in e]
        if missing:
            raise ValueError(f"{index}: case {key!r} lacks {', '.join(missing)}")
    return data


# ------------------------------------------------- what a run shows beside its own numbers
def best_known_for(tag: str, key: str) -> dict[str, Any] | None:
    """The stored best-known design of case ``key`` (``bench/bestknown``), when this study's task
    (``tag``: :func:`task_tag` of its ``[task]``) is the one it was found on (the default synthetic ESD
    recording, seed 0); None otherwise."""
    entry = load_bestknown(missing_ok=True).get(key)
    if entry is None or entry.get("task_tag") != tag:
        return None
    keep = ("coverage_pct", "area_cm2", "volume_cm3", "method", "seed", "evaluations_used", "ratio_to_default",
            "command", "design_file")
    return {k: entry[k] for k in keep if k in entry} | {"source": f"bench/bestknown ({tag})"}


def seed_spread_for(tag: str, key: str, *, max_evals: int) -> dict[str, Any] | None:
    """The stored seed-to-seed spread of case ``key`` (``bench/spread-results.json``, ``python bench/spread.py``),
    when this study's task (``tag``) and budget per start (``max_evals``) are the ones it was measured
    with; None otherwise."""
    data = load_spread()
    if data is None or data["task"] != tag or data.get("max_evals_per_start") != max_evals:
        return None
    entry = data["cases"].get(key)
    if entry is None:
        return None
    keep = ("seeds", "coverage_pct", "median_pct", "min_pct", "max_pct", "range_pp")
    return {k: entry[k] for k in keep} | {"source": f"bench/spread-results.json ({data['command']}; {data['task']})"}


def what_it_takes_for(tag: str, key: str) -> dict[str, Any] | None:
    """The stored "what it takes to reach the target" of case ``key`` (``cyclopt explore``, results in
    ``bench/explore-results/``), when this study's task (``tag``) is the one they were measured on; None
    otherwise."""
    path = bestknown_dir().parent / "explore-results" / f"{key.split('/', 1)[0]}.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    if data.get("task_tag") != tag:
        return None
    case = next((c for c in data["cases"] if c["case"] == key), None)
    if case is None:
        return None
    return {"answer": case["answer"], "target_pct": data["target_pct"], "evals_per_lever": data["evals_per_lever"],
            "seeds": data["seeds"], "method": data["method"],
            "levers": [{"lever": r["lever"], "coverage_pct": r["coverage_pct"]} for r in case["rows"]],
            "source": f"bench/explore-results/{path.name} (cyclopt explore; {data['task_tag']})"}
