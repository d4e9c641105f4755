"""results.json written compactly, its per-sample arrays in a .npz beside it (issue 24 item 3)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from cyclopt._json import loads_strict
from cyclopt.report.arrays import FLOAT32_KEYS, REF, join_arrays, split_arrays
from cyclopt.report.example import example_results
from cyclopt.report.schema import ResultsError, load_results, npz_path, pretty_path, read_results_json, save_results

#: Big enough that the per-sample arrays (tensions 200 × 6, codes, times) go to the npz.
SIZE = dict(cases=2, n_samples=200, grid=5, iterations=4)


@pytest.fixture(scope="module")
def results():
    return example_results(0, **SIZE)


def _compare(a, b, path="", f32=False, counts=None):
    """Assert trees ``a`` (original) and ``b`` (read back) are equal: exactly, except floats under a
    float32 key, which must equal their float32 rounding (relative error ≤ 2⁻²⁴). Counts the floats
    that the rounding changed."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _compare(a[k], b[k], f"{path}.{k}", f32 or k in FLOAT32_KEYS, counts)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b)):
            _compare(u, v, f"{path}[{i}]", f32, counts)
    elif isinstance(a, float) and f32 and a != b:
        assert b == float(np.float32(a)) and abs(b - a) <= 2.0 ** -24 * abs(a), (path, a, b)
        counts["rounded"] += 1
    else:
        assert type(a) is type(b) and a == b, (path, a, b)


def test_round_trip_equals_the_original_models(results, tmp_path):
    path = save_results(results, tmp_path / "results.json")
    data = loads_strict(path.read_text())  # strict JSON: no NaN / Infinity tokens
    assert data["npz"]["file"] == "results.npz" and len(data["npz"]["sha256"]) == 64
    assert data["cases"][0]["standard"]["tensions_n"] == {REF: "cases[0].standard.tensions_n"}
    assert "\n" not in path.read_text().rstrip("\n")  # compact: one line
    back = load_results(path)
    counts = {"rounded": 0}
    _compare(json.loads(results.to_json()), json.loads(back.to_json()), counts=counts)
    assert counts["rounded"] > 100  # the float32 arrays really went through the npz
    # the numbers of the tables are not arrays: exact
    assert [c.optimised.task_coverage_pct for c in back.cases] == [c.optimised.task_coverage_pct for c in results.cases]
    # saved again from what was read: the same bytes (float32 values are float32 already; deterministic zip)
    again = save_results(back, tmp_path / "again" / "results.json")
    assert npz_path(again).read_bytes() == npz_path(path).read_bytes()
    assert load_results(again) == back


def test_dtypes_are_chosen_per_array(results, tmp_path):
    path = save_results(results, tmp_path / "results.json")
    with np.load(npz_path(path)) as z:
        dtypes = {k: z[k].dtype for k in z.files}
    assert dtypes["cases[0].standard.tensions_n"] == np.float32
    assert dtypes["cases[0].task.times_s"] == np.float64  # not a float32 key: exact
    assert dtypes["cases[0].standard.cross_section.mask"] == np.bool_


def test_split_keeps_mixed_ragged_and_small_lists_and_stores_repeats_once():
    tree = {"mixed": [1, 2.0] * 40, "ragged": [[1, 2], [3]] * 40, "small": list(range(10)),
            "text": ["a"] * 100, "nulls": [None] * 100, "big": list(range(-300, 300)),
            "again": list(range(-300, 300)), "f": [0.1, None] * 50, "codes": [0, 1, 5] * 30}
    out, arrays = split_arrays(tree)
    for k in ("mixed", "ragged", "small", "text", "nulls"):
        assert out[k] == tree[k], k
    assert out["big"] == {REF: "big"} and out["again"] == {REF: "big"} and "again" not in arrays
    assert arrays["big"].dtype == np.int16 and arrays["codes"].dtype == np.int8 and arrays["f"].dtype == np.float64
    assert join_arrays(out, arrays) == tree  # null ↔ NaN, ints stay ints


def test_pretty_copy_on_request_and_no_stale_copy(results, tmp_path):
    path = save_results(results, tmp_path / "results.json", pretty=True)
    pretty = pretty_path(path)
    assert pretty.name == "results.pretty.json" and "\n " in pretty.read_text()
    assert load_results(pretty) == load_results(path)  # self-contained (arrays inline), the same results
    save_results(results, path)
    assert not pretty.exists()


def test_a_results_json_without_npz_still_loads(results, tmp_path):
    (tmp_path / "results.json").write_text(results.to_json())  # as older versions wrote it
    assert load_results(tmp_path / "results.json") == results
    inline = save_results(results, tmp_path / "inline" / "results.json", arrays=False)
    assert not npz_path(inline).exists() and load_results(inline) == results


def test_missing_damaged_or_mismatched_npz_is_a_named_error(results, tmp_path):
    path = save_results(results, tmp_path / "results.json")
    npz = npz_path(path)
    good = npz.read_bytes()
    npz.unlink()
    with pytest.raises(ResultsError, match=rf"{npz}: missing; {path} keeps its per-sample arrays there"):
        load_results(path)
    npz.write_bytes(good[: len(good) // 2])
    with pytest.raises(ResultsError, match=rf"{npz}: not the array file {path} was written with"):
        load_results(path)
    other = save_results(example_results(1, **SIZE), tmp_path / "other" / "results.json")
    npz.write_bytes(npz_path(other).read_bytes())  # a pair mixed up: a valid npz, but not this one's
    with pytest.raises(ResultsError, match="the pair is mismatched"):
        load_results(path)
    # a damaged zip whose hash is the one recorded (hand-edited JSON): still named, not a traceback
    data = json.loads(path.read_text())
    import hashlib

    npz.write_bytes(b"PK\x03\x04 not a zip")
    data["npz"]["sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
    path.write_text(json.dumps(data))
    with pytest.raises(ResultsError, match=rf"{npz}: damaged"):
        load_results(path)


def test_a_reference_to_a_missing_array_names_the_field(results, tmp_path):
    path = save_results(results, tmp_path / "results.json")
    npz = npz_path(path)
    with zipfile.ZipFile(npz) as z:
        keep = {n: z.read(n) for n in z.namelist() if not n.startswith("cases[0].standard.tensions_n")}
    with zipfile.ZipFile(npz, "w") as z:
        for n, b in keep.items():
            z.writestr(n, b)
    data = json.loads(path.read_text())
    import hashlib

    data["npz"]["sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
    path.write_text(json.dumps(data))
    with pytest.raises(ResultsError, match=r"cases\[0\]\.standard\.tensions_n: refers to array"):
        read_results_json(path)


def test_report_cli_reads_the_pair_and_exits_2_without_the_npz(results, tmp_path):
    from typer.testing import CliRunner

    from cyclopt.cli import app

    path = save_results(results, tmp_path / "results.json")
    r = CliRunner().invoke(app, ["report", str(path), "--out", str(tmp_path / "rep"), "--no-figures"])
    assert r.exit_code == 0, r.output
    npz_path(path).unlink()
    r = CliRunner().invoke(app, ["report", str(path), "--out", str(tmp_path / "rep"), "--no-figures"])
    assert r.exit_code == 2 and "results.npz: missing" in r.output
