"""Compare two runs' results: every number and design except wall times and meta.

Used to check that a speed-up changed no result (issue 17): run the quick preset
before and after, then

    .venv/bin/python bench/compare_runs.py before/ after/

Exit status 0 when Tables I and II, the baseline and every design are identical
(bitwise: floats compared with ==), 1 with the differences listed otherwise. The
reference data a run only shows (``best_known``, ``what_it_takes``: bench/bestknown/,
bench/explore-results/) is left out unless ``--with-references``. ``--float32``: floats are equal
when they round to the same float32, for a run from before results.npz (issue 24) against one after
it, which stores display arrays (tensions, positions, …) as float32.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from cyclopt.report.schema import read_results_json

#: Keys that hold wall-clock times (they differ run to run by nature).
TIME_KEYS = {"wall_time_s", "_wall_time_s", "timings_s", "times", "breakdown", "stages"}
#: Reference data the run shows but does not compute (bench/bestknown/, bench/explore-results/):
#: it changes when those files do. Compared only with --with-references.
REFERENCE_KEYS = {"best_known", "what_it_takes"}


def _same(a, b, float32: bool) -> bool:
    if a == b or (a != a and b != b):  # NaN equals NaN here
        return True
    return (float32 and isinstance(a, float) and isinstance(b, float)
            and bool(np.float32(a) == np.float32(b)))


def _walk(a, b, path, out, skip=TIME_KEYS | REFERENCE_KEYS, float32: bool = False):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in skip:
                continue
            if k not in a or k not in b:
                out.append(f"{path}/{k}: only in {'the first' if k in a else 'the second'}")
            else:
                _walk(a[k], b[k], f"{path}/{k}", out, skip, float32)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} vs {len(b)}")
        for i, (u, v) in enumerate(zip(a, b)):
            _walk(u, v, f"{path}[{i}]", out, skip, float32)
    elif not _same(a, b, float32):
        out.append(f"{path}: {str(a)[:60]} vs {str(b)[:60]}")


def compare(first: Path, second: Path, *, references: bool = False, float32: bool = False) -> list[str]:
    """Differences between two ``out/`` folders (results.json without ``meta`` and, unless
    ``references``, without the reference data of :data:`REFERENCE_KEYS`; designs/*.json)."""
    out: list[str] = []
    # the arrays of results.npz put back (a results.json of an older run holds them inline)
    ra = read_results_json(first / "results.json")
    rb = read_results_json(second / "results.json")
    ra.pop("meta", None)
    rb.pop("meta", None)
    _walk(ra, rb, "results.json", out, TIME_KEYS if references else TIME_KEYS | REFERENCE_KEYS, float32)
    da = {p.name for p in (first / "designs").glob("*.json")}
    db = {p.name for p in (second / "designs").glob("*.json")}
    for name in sorted(da ^ db):
        out.append(f"designs/{name}: only in one run")
    for name in sorted(da & db):
        if (first / "designs" / name).read_bytes() != (second / "designs" / name).read_bytes():
            out.append(f"designs/{name}: differs")
    return out


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    references = "--with-references" in argv
    float32 = "--float32" in argv
    argv = [a for a in argv if a not in ("--with-references", "--float32")]
    if len(argv) != 2:
        print(__doc__)
        return 2
    diffs = compare(Path(argv[0]), Path(argv[1]), references=references, float32=float32)
    for d in diffs[:50]:
        print(d)
    print("identical results" if not diffs else f"{len(diffs)} differences")
    return 1 if diffs else 0


if __name__ == "__main__":
    raise SystemExit(main())
