"""Benchmark: time of ``cyclopt.export.export_case`` per design (mesh, files, picture, sheet).

One warm-up export (imports: manifold3d, trimesh, matplotlib) is timed separately,
then 14 standard designs (straight and curved, varied x_front and L_entry; the
number ``make run`` exports) with the default ExportOptions.

Run: .venv/bin/python bench/export.py
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from cyclopt import standard_design
from cyclopt.export import export_case


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        export_case({"tool": standard_design()}, tmp, slug="warm-up")
        print(f"first export (imports included): {time.perf_counter() - t0:.2f} s")
        times, parts = [], []
        for k in range(14):
            curved = bool(k % 2)
            d = standard_design(x_front=0.07 + 0.002 * k, l_entry=0.04 + 0.001 * k,
                                bend_at=0.07 if curved else None, bend_y=0.3 if curved else 0.0)
            t0 = time.perf_counter()
            res = export_case({"tool": d}, tmp, slug=f"design-{k}")
            times.append(time.perf_counter() - t0)
            parts.append(res.timings_s)
        print(f"14 designs: mean {np.mean(times):.2f} s, max {np.max(times):.2f} s per design")
        for key in ("checks", "mesh", "files", "picture"):
            print(f"  {key:<8} mean {np.mean([p[key] for p in parts]):.3f} s")


if __name__ == "__main__":
    main()
