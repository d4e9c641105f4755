"""Design JSON is strict (issue 16): no strings or booleans as numbers, finite, sane bounds,
undecodable files are a named error (exit 2 at the CLI)."""

import json

import pytest
from typer.testing import CliRunner

import cyclopt
from cyclopt.design import Design, DesignError, load_design


def _std():
    return cyclopt.standard_design().to_dict()


@pytest.mark.parametrize("mutate,pattern", [
    (lambda d: d["scaffold"].update(radius="0.035"), r"scaffold\.radius: must be a JSON number, got string '0\.035'"),
    (lambda d: d["tool"].update(length=True), r"tool\.length: must be a JSON number, got boolean true"),
    (lambda d: d["tendons"][0].update(theta=False), r"tendons\[0\]\.theta: must be a JSON number, got boolean false"),
    (lambda d: d["tension"].update(max="60"), r"tension\.max: must be a JSON number"),
    (lambda d: d["tension"].update(max=1e6), r"tension: max = 1000000\.0 N is implausibly large"),
    (lambda d: d["tension"].update(max=float("inf")), r"tension\.max: must be a finite number"),
    (lambda d: d.update(tendons=d["tendons"] * 20), r"tendons: 120 tendons is more than the 64"),
])
def test_strict_numbers_and_bounds(mutate, pattern):
    d = _std()
    mutate(d)
    with pytest.raises(DesignError, match=pattern):
        Design.from_json(json.dumps(d), source="d.json")


def test_numpy_scalars_still_accepted():
    import numpy as np

    d = _std()
    d["scaffold"]["radius"] = np.float32(0.03)
    d["tendons"][0]["attach"] = np.int64(0)
    assert Design.from_dict(d).scaffold.radius == pytest.approx(0.03)


@pytest.mark.parametrize("text,pattern", [
    ('[1, 2]', "top level must be a JSON object"),
    ('"design"', "top level must be a JSON object"),
    ('{"scaffold": {"radius": 0.03, "radius": 0.04}}', "key 'radius' appears twice"),
    ('{"scaffold": NaN}', "scaffold"),
    ("[" * 100000, "invalid JSON"),
])
def test_malformed_json_is_a_design_error(text, pattern):
    with pytest.raises(DesignError, match=pattern):
        Design.from_json(text, source="d.json")


@pytest.mark.parametrize("raw,pattern", [
    (b"\xff\xfe{\x00}\x00", r"d\.json: line 1: not a UTF-8 text file"),
    (b'{"scaffold":\n {"radius": 0.0\xe9}}', r"d\.json: line 2: not a UTF-8 text file"),
    (bytes(range(256)), r"d\.json: line 2: not a UTF-8 text file \(byte 0x80 at offset 128\)"),
])
def test_undecodable_file_names_the_file(tmp_path, raw, pattern):
    p = tmp_path / "d.json"
    p.write_bytes(raw)
    with pytest.raises(DesignError, match=pattern):
        load_design(p)


def test_cli_exit_2_on_string_number(tmp_path):
    from cyclopt.cli import app

    d = _std()
    d["scaffold"]["radius"] = "0.035"
    p = tmp_path / "d.json"
    p.write_text(json.dumps(d))
    r = CliRunner().invoke(app, ["evaluate", str(p), str(tmp_path / "no-task.npz")])
    assert r.exit_code == 2, r.output
    assert "d.json" in r.output and "scaffold.radius" in r.output
