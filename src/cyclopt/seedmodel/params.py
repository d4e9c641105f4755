"""The reference's parameter file (``input.txt``), read as it is.

Format (``../shared/seed/reference-implementation.md``): a ``CYCLOPS_PARAM``
block of ``key value`` lines, then an ``OPTIMIZATION_PARAM`` block. Lengths in
the file are mm, angles deg, forces N, moments N·mm; :class:`ReferenceParams`
holds them in SI (m, rad, N, N·m): the conversion happens here, once.

Choices where the facts file is silent (docs/seedmodel.md): blank lines and
lines starting with ``#`` are skipped; a key may appear once; a block name may
stand alone on its line; ``end_effector_force_vectors K`` is followed by K
lines ``f_x f_y f_z``. ``mass_tool`` other than 0 and ``curved_tool 2`` are
refused (the facts do not say how the reference uses them).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..data.errors import DataFormatError

__all__ = ["ReferenceParams", "read_params", "format_params"]

_MM = 1e-3

# key -> (number of values, unit factor to SI); None for keys read but not used by the model.
_CYCLOPS_KEYS: dict[str, tuple[int | None, float]] = {
    "radius_tool": (1, _MM), "radius_scaffold": (1, _MM), "length_scaffold": (1, _MM),
    "length_overtube": (1, _MM), "dist_tool_back": (1, _MM), "num_tendons": (1, 1.0),
    "curved_tool": (1, 1.0), "min_tension": (1, 1.0), "max_tension": (1, 1.0),
    "orientation_limit": (1, math.pi / 180), "external_wrench": (6, 1.0), "mass_tool": (1, 1.0),
    "cg_tool": (None, _MM), "end_effector_force_vectors": (1, 1.0), "tool_tip_limit": (1, _MM),
    "angle_lower_limit": (1, math.pi / 180), "angle_upper_limit": (1, math.pi / 180),
}
_OPT_KEYS = ("num_runs", "pso_population_size", "pso_num_iters", "pfo_population_size",
             "pfo_num_iters", "pfo_resample_factor")
_REQUIRED = ("radius_scaffold", "length_scaffold", "num_tendons", "curved_tool", "min_tension",
             "max_tension", "end_effector_force_vectors")
_BLOCKS = ("CYCLOPS_PARAM", "OPTIMIZATION_PARAM")


class ReferenceParams(BaseModel):
    """The reference's parameters in SI units (frozen).

    Attributes
    ----------
    radius_tool, radius_scaffold, length_scaffold : float
        r_t, R_s, L_s in m (r_t defaults to the reference's 1.75 mm).
    num_tendons : int
    curved : bool
    min_tension, max_tension : float
        N.
    external_wrench : tuple of 6 floats
        (F_x, F_y, F_z) N, (M_x, M_y, M_z) N·m, in the base frame.
    forces : tuple of (f_x, f_y, f_z)
        The file's end-effector forces, N, base frame.
    extra : dict
        Every other key of the file, in SI (unused by the model; kept for the record).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    radius_tool: float = 1.75e-3
    radius_scaffold: float
    length_scaffold: float
    num_tendons: int
    curved: bool
    min_tension: float
    max_tension: float
    external_wrench: tuple[float, float, float, float, float, float] = (0.0,) * 6
    forces: tuple[tuple[float, float, float], ...]
    extra: dict[str, tuple[float, ...]] = {}

    @property
    def force_array(self) -> np.ndarray:
        """``(K, 3)`` end-effector forces, N."""
        return np.asarray(self.forces, dtype=float).reshape(-1, 3)


def _numbers(path, line_no, key, words):
    out = []
    for w in words:
        try:
            v = float(w)
        except ValueError:
            raise DataFormatError(path, line_no, f"{key}: {w!r} is not a number") from None
        if not math.isfinite(v):
            raise DataFormatError(path, line_no, f"{key}: {w!r} is not a finite number")
        out.append(v)
    return out


def read_params(path: str | os.PathLike) -> ReferenceParams:
    """Read a reference ``input.txt``.

    Raises
    ------
    DataFormatError
        Naming the file and line: unknown key, missing value, not a number, a
        key twice, a missing required key, a force line short, bad values.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise DataFormatError(path, None, f"cannot read the parameter file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise DataFormatError(path, None, "not a UTF-8 text file") from None
    lines = text.splitlines()
    block: str | None = None
    values: dict[str, tuple[float, ...]] = {}
    where: dict[str, int] = {}
    forces: list[tuple[float, float, float]] = []
    k = 0
    while k < len(lines):
        line_no = k + 1
        words = lines[k].split()
        k += 1
        if not words or words[0].startswith("#"):
            continue
        key = words[0]
        if key in _BLOCKS:
            if len(words) > 1:
                raise DataFormatError(path, line_no, f"block name {key} must stand alone on its line")
            block = key
            continue
        if block is None:
            raise DataFormatError(path, line_no, f"{key!r} before any block: the file starts with CYCLOPS_PARAM")
        known = _CYCLOPS_KEYS if block == "CYCLOPS_PARAM" else dict.fromkeys(_OPT_KEYS, (1, 1.0))
        if key not in known:
            raise DataFormatError(path, line_no, f"unknown key {key!r} in block {block} "
                                  f"(known: {', '.join(known)})")
        if key in values:
            raise DataFormatError(path, line_no, f"{key} appears twice (first on line {where[key]})")
        count, factor = known[key]
        nums = _numbers(path, line_no, key, words[1:])
        if not nums or (count is not None and len(nums) != count):
            raise DataFormatError(path, line_no, f"{key}: expected {count or 'one or more'} number(s), "
                                  f"got {len(nums)}")
        values[key] = tuple(v * factor for v in nums)
        where[key] = line_no
        if key == "end_effector_force_vectors":
            K = nums[0]
            if K != int(K) or K < 1:
                raise DataFormatError(path, line_no, f"end_effector_force_vectors: the count must be a "
                                      f"positive integer, got {words[1]!r}")
            for _ in range(int(K)):
                if k >= len(lines) or not lines[k].split():
                    raise DataFormatError(path, k + 1, f"end_effector_force_vectors {int(K)}: expected "
                                          f"{int(K)} lines 'f_x f_y f_z' (N), found {len(forces)}")
                f = _numbers(path, k + 1, "end-effector force", lines[k].split())
                if len(f) != 3:
                    raise DataFormatError(path, k + 1, f"end-effector force: expected 3 numbers f_x f_y f_z "
                                          f"(N), got {len(f)}")
                forces.append((f[0], f[1], f[2]))
                k += 1
    for key in _REQUIRED:
        if key not in values:
            raise DataFormatError(path, None, f"missing required key {key} in block CYCLOPS_PARAM")

    def one(key):
        return values[key][0]

    def check(ok, key, msg):
        if not ok:
            raise DataFormatError(path, where.get(key), f"{key}: {msg}")

    n = one("num_tendons")
    check(n == int(n) and n >= 6, "num_tendons", f"must be an integer ≥ 6, got {n:g}")
    curved = one("curved_tool")
    check(curved in (0.0, 1.0), "curved_tool", f"0 (straight) or 1 (curved) supported, got {curved:g} "
          "(2, the reference's later general variant, is not described by the facts file)")
    for key in ("radius_scaffold", "length_scaffold"):
        check(one(key) > 0, key, f"must be positive (mm), got {one(key) / _MM:g}")
    if "radius_tool" in values:
        check(one("radius_tool") >= 0, "radius_tool", "must be non-negative (mm)")
    tmin, tmax = one("min_tension"), one("max_tension")
    check(0 <= tmin < tmax, "max_tension", f"need 0 ≤ min_tension < max_tension (N), got {tmin:g}, {tmax:g}")
    check(values.get("mass_tool", (0.0,))[0] == 0.0, "mass_tool",
          "a tool mass other than 0 is not supported (the facts file does not say how the reference uses it)")
    W = values.get("external_wrench", (0.0,) * 6)
    wrench = (W[0], W[1], W[2], W[3] * _MM, W[4] * _MM, W[5] * _MM)  # N·mm -> N·m
    extra = {key: v for key, v in values.items() if key not in _REQUIRED + ("radius_tool", "external_wrench")}
    return ReferenceParams(
        radius_tool=values.get("radius_tool", (1.75e-3,))[0], radius_scaffold=one("radius_scaffold"),
        length_scaffold=one("length_scaffold"), num_tendons=int(n), curved=bool(curved),
        min_tension=tmin, max_tension=tmax, external_wrench=wrench, forces=tuple(forces), extra=extra,
    )


def format_params(params: ReferenceParams) -> str:
    """The parameter file text (mm, N, deg) for ``params``; :func:`read_params` reads it back."""
    mm = 1 / _MM
    W = params.external_wrench
    lines = [
        "CYCLOPS_PARAM",
        f"radius_tool {params.radius_tool * mm!r}",
        f"radius_scaffold {params.radius_scaffold * mm!r}",
        f"length_scaffold {params.length_scaffold * mm!r}",
        f"num_tendons {params.num_tendons}",
        f"curved_tool {int(params.curved)}",
        f"min_tension {params.min_tension!r}",
        f"max_tension {params.max_tension!r}",
        "external_wrench " + " ".join(repr(v) for v in (W[0], W[1], W[2], W[3] * mm, W[4] * mm, W[5] * mm)),
        "mass_tool 0",
        f"end_effector_force_vectors {len(params.forces)}",
    ]
    lines += [" ".join(repr(float(v)) for v in f) for f in params.forces]
    return "\n".join(lines) + "\n"
