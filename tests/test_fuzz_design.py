"""Fuzz the design JSON loader (issue 16): a mutated design file is either a :class:`DesignError`
naming the file, or a valid design whose every number is finite and within the documented
bounds; at the CLI (``cyclopt evaluate``) it is exit 2 with the file named, never a traceback.

Mutations of the standard and of random designs: a number replaced by a string, a boolean,
null, NaN, ±Infinity, a huge or negative value, a list or an object; a key dropped, renamed or
duplicated; a tendon dropped or duplicated; the text truncated, or re-encoded (UTF-16, Latin-1
with a non-ASCII byte, a random byte inserted). Deterministic ``ci`` profile of ``conftest.py``.
"""

import json
import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import cyclopt
from cyclopt.design import Design, DesignError, load_design, random_design

REPLACEMENTS = st.sampled_from(["0.035", "abc", True, False, None, float("nan"), float("inf"), -float("inf"), 1e300,
                                -1e300, -0.01, 0, 35.0, 1000.0, 1e6, 10**30, [0.03], {"v": 1}, ""])


def _paths(d, prefix=()):
    """Every (path, value) leaf of a JSON document."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, prefix + (i,))
    else:
        yield prefix, d


def _set(d, path, value):
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


def _del(d, path):
    for p in path[:-1]:
        d = d[p]
    del d[path[-1]]


@st.composite
def design_texts(draw):
    base = (cyclopt.standard_design() if draw(st.booleans())
            else random_design(draw(st.integers(0, 1000)), n_tendons=draw(st.integers(6, 9)), curved=draw(st.booleans())))
    d = base.to_dict()
    leaves = list(_paths(d))
    ops = []
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["value", "value", "value", "drop-key", "rename-key", "tendons", "text"]))
        path, _ = leaves[draw(st.integers(0, len(leaves) - 1))]
        if kind == "value":
            v = draw(REPLACEMENTS)
            _set(d, path, v)
            ops.append((kind, path, v))
        elif kind == "drop-key":
            _del(d, path)
            leaves = list(_paths(d))
            ops.append((kind, path))
        elif kind == "rename-key" and isinstance(path[-1], str):
            parent = d
            for p in path[:-1]:
                parent = parent[p]
            parent[path[-1] + "_mm"] = parent.pop(path[-1])
            leaves = list(_paths(d))
            ops.append((kind, path))
        elif kind == "tendons":
            i = draw(st.integers(0, len(d["tendons"]) - 1))
            if draw(st.booleans()):
                d["tendons"].pop(i)
            else:
                d["tendons"] += [d["tendons"][i]] * draw(st.integers(1, 70))
            leaves = list(_paths(d))
            ops.append((kind, i))
    text = json.dumps(d, indent=2)
    raw = text.encode()
    for kind in [o for o in [draw(st.sampled_from([None, None, "truncate", "utf-16", "latin-1", "byte", "dup-key"]))] if o]:
        if kind == "truncate":
            raw = raw[: draw(st.integers(0, len(raw) - 1))]
        elif kind == "utf-16":
            raw = text.encode("utf-16")
        elif kind == "latin-1":
            raw = text.replace('"scaffold"', '"scaffold", "note": "caf\u00e9"', 1).encode("latin-1")
        elif kind == "byte":
            k = draw(st.integers(0, len(raw)))
            raw = raw[:k] + bytes([draw(st.integers(0x80, 0xFF))]) + raw[k:]
        elif kind == "dup-key":
            raw = text.replace('"tool": {', '"tool": {"length": 0.1, ', 1).encode()
        ops.append((kind,))
    return raw, ops


def _check_valid(design: Design):
    d = design.to_dict()
    for path, v in _paths(d):
        if v is None:
            assert path == ("tool", "bend_at")
            continue
        assert type(v) is float and math.isfinite(v), (path, v)
    assert 6 <= design.n_tendons <= 64
    assert 0 < design.scaffold.radius <= 1.0 and 0 < design.scaffold.length <= 1.0
    assert 0 <= design.tension.min < design.tension.max <= 1000.0
    assert np.all(design.attach >= 0) and np.all(design.attach <= design.tool.length)


@settings(max_examples=150)
@given(case=design_texts())
def test_fuzz_design_json(case):
    raw, ops = case
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "fuzzed-design.json"
        p.write_bytes(raw)
        try:
            design = load_design(p)
        except DesignError as exc:
            assert "fuzzed-design.json" in str(exc), str(exc)
            return
    _check_valid(design)
    # what was accepted round-trips exactly
    assert Design.from_json(design.to_json()) == design
    # booleans and strings never pass as numbers
    for op in ops:
        if op[0] == "value" and isinstance(op[2], (bool, str)) and op[1] != ("tool", "bend_at"):
            raise AssertionError(f"{op} was accepted")


@settings(max_examples=10)
@given(case=design_texts())
def test_fuzz_design_cli_exit_codes(case):
    """``cyclopt evaluate`` on a fuzzed design: exit 2 naming the file unless the design is valid."""
    from typer.testing import CliRunner

    from cyclopt.cli import app

    raw, _ = case
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "fuzzed-design.json"
        p.write_bytes(raw)
        try:
            load_design(p)
        except DesignError:
            r = CliRunner().invoke(app, ["evaluate", str(p), str(Path(d) / "missing.npz")])
            assert r.exit_code == 2, (r.output, r.exception)
            assert "fuzzed-design.json" in r.output


@settings(max_examples=80)
@given(case=st.data())
def test_fuzz_ingest_options_json(case):
    """The ingest options file (``ingest.json`` from ``cyclopt synth``): a mutated one is a
    :class:`DataFormatError` naming the file, or options whose every number is finite."""
    from cyclopt.data.errors import DataFormatError
    from cyclopt.data.pipeline import IngestOptions, load_options

    base = json.loads(_ingest_json())
    leaves = list(_paths(base))
    path, _ = leaves[case.draw(st.integers(0, len(leaves) - 1))]
    kind = case.draw(st.sampled_from(["value", "value", "drop", "truncate", "latin-1"]))
    if kind == "value":
        _set(base, path, case.draw(REPLACEMENTS))
    elif kind == "drop":
        _del(base, path)
    raw = json.dumps(base).encode()
    if kind == "truncate":
        raw = raw[: case.draw(st.integers(0, len(raw) - 1))]
    elif kind == "latin-1":
        raw = json.dumps(base, ensure_ascii=False).replace('"left"', '"l\u00e9ft"', 1).encode("latin-1")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "fuzzed-ingest.json"
        p.write_bytes(raw)
        try:
            opts = load_options(p)
        except DataFormatError as exc:
            assert "fuzzed-ingest.json" in str(exc), str(exc)
            return
    assert isinstance(opts, IngestOptions) and opts.instruments
    for _, v in _paths(json.loads(opts.model_dump_json())):
        assert not isinstance(v, float) or math.isfinite(v)


def _ingest_json() -> str:
    from cyclopt.data.synth import esd_recording

    global _INGEST_JSON
    if _INGEST_JSON is None:
        with tempfile.TemporaryDirectory() as d:
            rec = esd_recording(3, d, preset="mockup", duration=12.0, write_truth=False)
            _INGEST_JSON = (rec.directory / "ingest.json").read_text()
    return _INGEST_JSON


_INGEST_JSON = None
