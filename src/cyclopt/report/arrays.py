"""results.json's large arrays in a compressed ``.npz`` beside it (issue 24 item 3).

Most of a run's results.json is per-sample arrays (tensions, margins, miss codes, sample times,
task positions, mesh previews). :func:`split_arrays` takes every *rectangular numeric* array of at
least :data:`MIN_ELEMENTS` values out of a JSON tree (the dumped :class:`~cyclopt.report.schema.Results`)
and leaves ``{"$npz": KEY}`` in its place; KEY is the array's path in the file, e.g.
``cases[0].optimised.tensions_n``. :func:`write_npz` writes them to one deterministic, compressed
``.npz`` (same arrays, same bytes) and returns its SHA-256, which results.json records so that a
mismatched pair is a named error (:func:`read_npz`). :func:`join_arrays` puts them back.

The dtype of each array is chosen from its values, so that it reads back as it was written:

- booleans → ``bool``;
- integers → the smallest of ``int8``, ``int16``, ``int32``, ``int64`` that holds them (exact);
- floats (``null`` = NaN) → ``float32`` under a key of :data:`FLOAT32_KEYS` (display data whose
  precision float32 keeps: relative error ≤ 2⁻²⁴ ≈ 6e-8, i.e. ≤ 6 nm on a 0.1 m position, ≤ 4 µN on
  a 60 N tension), else ``float64`` (exact).

Lists mixing types, ragged lists, strings and arrays under :data:`MIN_ELEMENTS` stay in the JSON.
Identical arrays (the same samples' times under every design of an instrument) are stored once.
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._atomic import atomic_write_bytes

__all__ = ["MIN_ELEMENTS", "FLOAT32_KEYS", "REF", "ArraysError", "split_arrays", "join_arrays", "write_npz",
           "read_npz"]

#: Arrays with fewer values stay in the JSON (small tables stay readable there).
MIN_ELEMENTS = 64
#: An array of floats whose path in the file passes through one of these keys is stored as float32.
FLOAT32_KEYS = frozenset({"tensions_n", "margin_n", "deficit_n", "positions_m", "quaternions_wxyz", "forces_n",
                          "workspace_points_m", "preview_vertices_m", "task_positions_m"})
#: The key of the object that stands for an array in the JSON.
REF = "$npz"

_INTS = (np.int8, np.int16, np.int32, np.int64)
#: A fixed time stamp for every member, so that the same arrays give the same bytes (and hash).
_EPOCH = (1980, 1, 1, 0, 0, 0)


class ArraysError(ValueError):
    """The ``.npz`` of a results.json is missing, damaged or not the one it records."""


_KIND = {bool: "bool", int: "int", float: "float", type(None): "float"}


def _shape_and_kind(v: list) -> tuple[tuple[int, ...], str] | None:
    """Shape and kind ("bool", "int", "float"; null counts as a float) of a rectangular list of scalars, else None."""
    kinds: set[str] = set()

    def shape(x: list) -> tuple[int, ...] | None:
        if not x:
            return None
        if isinstance(x[0], list):
            if not all(isinstance(y, list) for y in x):
                return None
            first = shape(x[0])
            if first is None or any(shape(y) != first for y in x[1:]):
                return None
            return (len(x), *first)
        types = set(map(type, x))  # the innermost rows: one pass at C speed
        if not types <= _KIND.keys():
            return None
        kinds.update(_KIND[t] for t in types)
        return (len(x),)

    s = shape(v)
    if s is None or len(kinds) > 1 or (kinds == {"float"} and _all_none(v)):
        return None  # mixed types keep their JSON types; an all-null list says nothing an array would
    return s, next(iter(kinds))


def _all_none(v) -> bool:
    return all(_all_none(x) for x in v) if isinstance(v, list) else v is None


def _as_array(v: list, kind: str, float32: bool) -> np.ndarray | None:
    if kind == "bool":
        return np.array(v, dtype=bool)
    if kind == "int":
        try:
            a = np.array(v, dtype=np.int64)
        except OverflowError:
            return None  # beyond int64: JSON keeps it exactly
        lo, hi = int(a.min()), int(a.max())
        t = next(t for t in _INTS if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max)
        return a.astype(t)
    a = np.array(v, dtype=np.float64)  # None → NaN
    if float32:
        b = a.astype(np.float32)
        if np.array_equal(np.isfinite(b), np.isfinite(a)):  # no finite value beyond float32's range
            return b
    return a


def split_arrays(tree: Any, *, min_elements: int = MIN_ELEMENTS) -> tuple[Any, dict[str, np.ndarray]]:
    """``tree`` (JSON-ready: dicts, lists, scalars) with its large arrays replaced by references.

    Returns
    -------
    (tree, arrays)
        The tree with ``{"$npz": key}`` where each array was, and ``key → array`` (one entry per
        distinct array; a repeated array's reference names its first occurrence).
    """
    arrays: dict[str, np.ndarray] = {}
    seen: dict[tuple[str, tuple[int, ...], bytes], str] = {}

    def walk(x, path: str, f32: bool):
        if isinstance(x, dict):
            return {k: walk(v, f"{path}.{k}" if path else k, f32 or k in FLOAT32_KEYS) for k, v in x.items()}
        if not isinstance(x, list) or not x:
            return x
        # At least this many values if the list is rectangular: a short one is not looked at.
        if len(x) * (len(x[0]) if isinstance(x[0], list) else 1) >= min_elements:
            found = _shape_and_kind(x)
            if found is not None and math.prod(found[0]) >= min_elements:
                a = _as_array(x, found[1], f32)
                if a is not None:
                    sig = (a.dtype.str, a.shape, hashlib.sha256(a.tobytes()).digest())
                    key = seen.setdefault(sig, path)
                    if key == path:
                        arrays[key] = a
                    return {REF: key}
        if not any(isinstance(v, (list, dict)) for v in x):
            return x  # scalars only: nothing inside to take out
        return [walk(v, f"{path}[{i}]", f32) for i, v in enumerate(x)]

    return walk(tree, "", False), arrays


def _to_list(a: np.ndarray) -> list:
    out = a.tolist()
    if a.dtype.kind == "f" and np.isnan(a).any():
        return _nan_to_none(out)
    return out


def _nan_to_none(x):
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return None if x != x else x


def join_arrays(tree: Any, arrays: Mapping[str, np.ndarray], *, source: str = "results") -> Any:
    """:func:`split_arrays` undone: each ``{"$npz": key}`` replaced by ``arrays[key]`` as lists.

    Raises
    ------
    ArraysError
        A reference to an array ``arrays`` lacks (naming the field and the key).
    """
    def walk(x, path: str):
        if isinstance(x, dict):
            if set(x) == {REF}:
                key = x[REF]
                if not isinstance(key, str) or key not in arrays:
                    raise ArraysError(f"{source}: {path or '(top level)'}: refers to array {key!r}, which the "
                                      "npz file does not hold")
                return _to_list(arrays[key])
            return {k: walk(v, f"{path}.{k}" if path else k) for k, v in x.items()}
        if isinstance(x, list):
            return [walk(v, f"{path}[{i}]") for i, v in enumerate(x)]
        return x

    return walk(tree, "")


def write_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> str:
    """Write ``arrays`` to ``path`` (a compressed ``.npz``, atomically); returns the file's SHA-256 (hex).

    Written member by member with a fixed time stamp, so the same arrays give the same bytes.
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, a in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(a), allow_pickle=False)
    data = buf.getvalue()
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def read_npz(path: str | os.PathLike, sha256: str | None, *, owner: str = "results.json") -> dict[str, np.ndarray]:
    """The arrays of ``path``, checked against the SHA-256 ``owner`` records for it.

    Raises
    ------
    ArraysError
        Naming ``path`` (and ``owner``): missing, unreadable, not the file ``owner`` was written with,
        or damaged.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ArraysError(f"{path}: missing; {owner} keeps its per-sample arrays there (copy the two files "
                          "together)") from None
    except OSError as exc:
        raise ArraysError(f"{path}: cannot read it: {exc.strerror}") from None
    got = hashlib.sha256(data).hexdigest()
    if sha256 is not None and got != sha256:
        raise ArraysError(f"{path}: not the array file {owner} was written with (its SHA-256 is {got[:16]}…, "
                          f"{owner} records {str(sha256)[:16]}…): the pair is mismatched or the file damaged")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ArraysError(f"{path}: damaged ({type(exc).__name__}: {str(exc)[:200]})") from None
