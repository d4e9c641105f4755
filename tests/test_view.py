"""``cyclopt view`` without a browser: fields and bounds, live numbers, history, files, the server's guards.

The task is a short synthetic ESD recording through the real pipeline (20 s, ~1.5k samples per
hand), the design the best-known left double-curvature design of bench/bestknown. The server
tests start the command line as a subprocess on a free port and wait for the address it prints.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from _view_server import DESIGN, RIGHT, ROOT, Server, make_small_task  # noqa: E402  # after the skips


@pytest.fixture(scope="session")
def small_task(tmp_path_factory) -> Path:
    return make_small_task(tmp_path_factory)


@pytest.fixture(scope="module")
def session(small_task, tmp_path_factory):
    from cyclopt.view.open import open_session

    return open_session(DESIGN, task_path=small_task, out_dir=tmp_path_factory.mktemp("view-out"))


# ------------------------------------------------------------------ fields
def test_fields_convert_units_and_name_the_bound_they_break():
    from cyclopt.design import load_design
    from cyclopt.view.fields import FieldError, Limits, apply_changes, fields_of

    d = load_design(DESIGN)
    lim = Limits.from_space_of(d)
    f = {x.key: x for x in fields_of(d, lim)}
    assert f["tendons.1.feed_x"].value == pytest.approx(d.tendons[1].feed_x * 1e3)
    assert f["tool.bend_y"].unit == "°" and f["tool.bend_y"].upper == pytest.approx(60.0)
    new = apply_changes(d, {"tendons.1.feed_x": "50", "tendons.1.theta": "30", "tension.max": 45}, lim)
    assert new.tendons[1].feed_x == pytest.approx(0.05) and new.tendons[1].theta == pytest.approx(math.radians(30))
    assert new.tension.max == 45.0 and new.tendons[0] == d.tendons[0]
    with pytest.raises(FieldError, match=r"expected a number, got 'abc'") as exc:
        apply_changes(d, {"tendons.0.theta": "abc"}, lim)
    assert exc.value.key == "tendons.0.theta"
    lo, hi = f["tendons.0.feed_x"].lower, f["tendons.0.feed_x"].upper
    with pytest.raises(FieldError, match=rf"x1 = 99 mm is outside its bounds \[{lo:.6g}, {hi:.6g}\] mm"):
        apply_changes(d, {"tendons.0.feed_x": "99"}, lim)
    with pytest.raises(FieldError, match=r"outside its bounds \[0, 360\]"):
        apply_changes(d, {"tendons.0.theta": "-10"}, lim)
    with pytest.raises(FieldError, match=r"a_L \(bend\) = 10 mm is outside its bounds"):  # before an attachment
        apply_changes(d, {"tool.bend_at": "10"}, lim)
    with pytest.raises(FieldError, match="whole number"):
        apply_changes(d, {"n_tendons": "6.5"}, lim)
    with pytest.raises(FieldError, match="no such field"):
        apply_changes(d, {"scaffold.radius": "30"}, lim)
    with pytest.raises(FieldError, match="min = 60.0 N must be smaller than max"):  # the model's own rule
        apply_changes(d, {"tension.min": "60"}, lim)


def test_tendon_count_and_straight_tool_edits():
    from cyclopt.design import load_design
    from cyclopt.view.fields import Limits, apply_changes

    d = load_design(DESIGN)
    lim = Limits.from_space_of(d)
    seven = apply_changes(d, {"n_tendons": "7"}, lim)
    assert seven.n_tendons == 7 and seven.tendons[:6] == d.tendons
    assert apply_changes(seven, {"n_tendons": 6}, lim) == d
    straight = apply_changes(d, {"tool.bend_at": ""}, lim)
    assert not straight.tool.curved and straight.tool.bend_y == 0.0


# ------------------------------------------------------------------ live numbers
def test_live_numbers_equal_the_objective_and_evaluate(session, small_task):
    from cyclopt.commands.workspace import load_task_track
    from cyclopt.problem import DesignProblem, DesignSpace
    from cyclopt.view.fields import Limits, apply_changes

    model = session.models["left"]
    d = apply_changes(session.design["left"], {"tension.max": "15"}, Limits.from_space_of(session.design["left"]))
    ev = model.evaluate(d)
    problem = DesignProblem(DesignSpace.for_design(d), load_task_track(small_task, "left"), model.options)
    coverage, _, _, n_cov = problem.coverage(d)
    assert ev["n_covered"] == n_cov and ev["coverage_pct"] == pytest.approx(100 * coverage)
    assert 0 < ev["coverage_pct"] < 100  # the edit moved it off 99.3 %: the test could fail
    assert ev["area_cm2"] == pytest.approx(problem.workspace(d, "area")[0] * 1e4)
    assert sum(ev["counts"].values()) == ev["n_samples"] == len(ev["codes"])
    assert ev["counts"]["tension_min_max"] + ev["counts"]["tension_max"] + ev["counts"]["tension_min"] > 0
    assert set(ev["violations_mm"]) >= {"crossing", "holes", "x_distance"}
    prof = model.tension_profile(d, int(np.flatnonzero(np.array(ev["codes"]) >= 5)[0]))
    assert prof["kind"] == "closest" and prof["margin_n"] < 0 and (prof["at_min"] or prof["at_max"])


def test_history_preview_and_save(session, tmp_path):
    from cyclopt.design import load_design
    from cyclopt.view.fields import FieldError

    start = session.design["left"]
    s = session.preview("left", {"tendons.0.attach": "10"})
    assert s["preview"] and s["design"]["left"]["tendons"][0]["attach"] == pytest.approx(0.01)
    assert session.design["left"] == start  # a preview commits nothing
    s = session.edit("left", {"tendons.0.attach": "10"})
    assert s["undo"] and not s["redo"]
    s = session.undo()
    assert session.design["left"] == start and s["redo"]
    session.redo()
    assert session.design["left"].tendons[0].attach == pytest.approx(0.01)
    with pytest.raises(FieldError, match="outside its bounds"):
        session.edit("left", {"tendons.0.attach": "500"})
    assert session.design["left"].tendons[0].attach == pytest.approx(0.01)  # refused: unchanged
    out = session.save(tmp_path / "saved.json")
    assert load_design(out["path"]) == session.design["left"]
    with pytest.raises(FieldError, match="ends in .json"):
        session.save(tmp_path / "saved.txt")
    session.undo()


def test_pose_geometry(session):
    from cyclopt.kinematics import attachment_points, tool_pose_from_tip_pose

    k = session.n_synced // 2
    p = session.pose(k)["hands"]["left"]
    tr, d = session.synced["left"], session.design["left"]
    o, R_T = tool_pose_from_tip_pose(d.tool, tr.positions[k:k + 1], tr.rotations[k:k + 1])
    np.testing.assert_allclose(np.array(p["attach_mm"]), attachment_points(d, o, R_T)[0] * 1e3, atol=1e-3)
    np.testing.assert_allclose(p["axis_mm"][0], o[0] * 1e3, atol=1e-3)
    np.testing.assert_allclose(p["axis_mm"][-1], tr.positions[k] * 1e3, atol=1e-3)
    assert len(p["axis_mm"]) == 3  # curved: origin, bend, tip
    assert p["tensions"]["kind"] in ("l1", "closest")


def test_both_instruments_with_collisions(small_task, tmp_path):
    from cyclopt.bimanual.design import BimanualDesign, save_bimanual
    from cyclopt.design import load_design
    from cyclopt.view.open import open_session

    path = tmp_path / "pair.json"
    save_bimanual(BimanualDesign.from_designs({"left": load_design(DESIGN), "right": load_design(RIGHT)}), path)
    s = open_session(path, task_path=small_task, out_dir=tmp_path)
    st = s.state()
    assert st["hands"] == ["left", "right"] and st["bimanual"]
    col = s.details()["collisions"]
    assert col["n_samples"] == s.n_synced and 0 <= col["n_colliding"] <= col["n_samples"]
    assert len(col["colliding"]) == col["n_colliding"]
    assert set(s.pose(0)["hands"]) == {"left", "right"}
    s.edit("right", {"tension.max": "30"})
    saved = s.save(tmp_path / "pair-edited.json")
    assert "hands" in json.loads(Path(saved["path"]).read_text())  # saved back as a bimanual design


def test_optimise_from_here_improves_or_holds_and_cancels(session):
    from cyclopt.view.optimise import OptimiseJob

    problem, x0, cfg, label = session.source.optimiser("left", session.design["left"])
    model = session.models["left"]
    job = OptimiseJob(problem, x0, cfg=cfg, max_evals=200, seed=1, label=label,
                      evaluate_full=lambda d: model.evaluate(d, rules=False)).start()
    assert job.join(timeout=600)
    st = job.status()
    assert st["state"] == "done" and st["nfev"] == 200 and st["best_value"] <= st["start_value"]
    job = OptimiseJob(problem, x0, cfg=cfg, max_evals=100_000, seed=1, label=label,
                      evaluate_full=lambda d: model.evaluate(d, rules=False))
    job.cancel()  # before the first iteration: it stops after it
    job.start()
    assert job.join(timeout=600)
    st = job.status()
    assert st["state"] == "cancelled" and 0 < st["nfev"] < 100_000


def test_case_from_a_run_design_file_name():
    from cyclopt.study.config import ConfigError, load_preset
    from cyclopt.view.open import find_case

    cfg = load_preset("full")
    case, hand = find_case(cfg, None, Path("out/designs/left-double-curvature-70-mm-optimised.json"), None)
    assert case.name == "double curvature, 70 mm" and hand == "left"
    case, hand = find_case(cfg, "right-single-curvature-70-mm", None, None)
    assert case.name == "single curvature, 70 mm" and hand == "right"
    assert find_case(cfg, None, Path("mine.json"), None) == (None, None)
    with pytest.raises(ConfigError, match="no such case"):
        find_case(cfg, "triple curvature", None, None)


# ------------------------------------------------------------------ the server
def test_host_rules():
    from cyclopt.view.server import HostError, allowed_hosts, check_host

    check_host("127.0.0.1", False)
    check_host("::1", False)
    check_host("localhost", False)
    for host in ("0.0.0.0", "192.168.1.5", "::"):
        with pytest.raises(HostError, match="--allow-remote"):
            check_host(host, False)
        check_host(host, True)
    with pytest.raises(HostError, match="expected an IP address"):
        check_host("example.com", True)
    assert "evil.example" not in allowed_hosts("127.0.0.1") and "localhost" in allowed_hosts("127.0.0.1")


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    code = "from cyclopt.cli import main; main()"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600,
                          cwd=kw.get("cwd", ROOT))


def test_cli_refuses_a_non_local_host_and_bad_input(tmp_path):
    r = _cli("view", str(DESIGN), "--host", "0.0.0.0", "--no-browser")
    assert r.returncode == 2 and "--allow-remote" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.json"
    bad.write_text('{"scaffold": {"radius": 35, "length": 0.1}}')
    r = _cli("view", str(bad), "--task", str(tmp_path / "none.npz"), "--no-browser")
    assert r.returncode == 2 and "error:" in r.stderr and "Traceback" not in r.stderr
    r = _cli("view", str(DESIGN), "--case", "double curvature, 70 mm", "--no-browser")
    assert r.returncode == 2 and "--config" in r.stderr


@pytest.fixture(scope="module")
def server(small_task, tmp_path_factory):
    srv = Server(str(DESIGN), "--task", str(small_task), "--out", str(tmp_path_factory.mktemp("served")))
    yield srv
    srv.stop()


def test_server_serves_its_assets_and_nothing_else(server):
    status, body = server.request("GET", "/")
    assert status == 200 and b"/assets/view.js" in body
    for name in ("view.js", "view.css", "plotly.min.js"):
        status, body = server.request("GET", f"/assets/{name}")
        assert status == 200 and len(body) > 100, name
    assert server.request("GET", "/api/health") == (200, b'{"ok": true}')
    for path in (b"/assets/../pyproject.toml", b"/assets/%2e%2e/%2e%2e/pyproject.toml", b"/assets/..%2f..%2fpyproject.toml",
                 b"/assets/view.js/../../../pyproject.toml", b"/etc/passwd", b"/assets/index.html",
                 b"/assets/" + b"..%2F" * 8 + b"etc%2Fpasswd", b"/src/cyclopt/view/app.py", b"/api/files/1/view.js",
                 b"/api/files/../../pyproject.toml", b"//etc/passwd"):
        reply = server.raw(b"GET " + path + b" HTTP/1.1")
        head = reply.split(b"\r\n", 1)[0]
        assert b" 404 " in head or b" 400 " in head, (path, head)
        assert b"[project]" not in reply and b"root:" not in reply and b"import" not in reply, path


def test_server_guards_hosts_methods_and_input(server):
    status, body = server.request("GET", "/api/health", headers={"Host": "evil.example:80"})
    assert status == 400  # DNS rebinding: another name for this address is refused
    status, body = server.request("POST", "/api/edit", body="changes=1",
                                  headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert status == 415  # a form another site could post without a preflight
    status, body = server.request("POST", "/api/edit", body={"changes": {"tendons.0.theta": "abc"}})
    assert status == 422 and json.loads(body)["key"] == "tendons.0.theta" and "expected a number" in json.loads(body)["error"]
    status, body = server.request("POST", "/api/edit", body={"changes": {"tool.length": "500"}})
    assert status == 422 and "outside its bounds [" in json.loads(body)["error"]
    status, body = server.request("GET", "/api/pose?k=999999")
    assert status == 422 and "outside the task" in json.loads(body)["error"]
    status, body = server.request("POST", "/api/optimise", body={"max_evals": "many"})
    assert status == 422 and json.loads(body)["key"] == "max_evals"


def test_server_edit_save_export_and_optimise(server, tmp_path):
    from cyclopt.design import load_design

    status, body = server.request("POST", "/api/edit", body={"hand": "left", "changes": {"tension.max": "15"}})
    assert status == 200
    state = json.loads(body)
    cov = state["evaluation"]["left"]["coverage_pct"]
    target = tmp_path / "edited.json"
    status, body = server.request("POST", "/api/save", body={"path": str(target)})
    assert status == 200 and load_design(target).tension.max == 15.0
    status, body = server.request("POST", "/api/export", body={})
    assert status == 200, body
    res = json.loads(body)
    status, part = server.request("GET", res["urls"]["3mf"])
    assert status == 200 and part[:2] == b"PK"  # a 3MF is a zip
    status, body = server.request("POST", "/api/optimise", body={"hand": "left", "max_evals": 100_000})
    assert status == 200 and json.loads(body)["state"] == "running"
    status, body = server.request("POST", "/api/optimise/cancel", body={})
    assert status == 200
    deadline = time.monotonic() + 600  # a failure bound only: it stops after the iteration in flight
    while json.loads(server.request("GET", "/api/optimise")[1])["state"] == "running":
        assert time.monotonic() < deadline
        time.sleep(0.2)  # poll interval
    st = json.loads(server.request("GET", "/api/optimise")[1])
    assert st["state"] == "cancelled" and st["nfev"] < 100_000
    assert json.loads(server.request("GET", "/api/state")[1])["evaluation"]["left"]["coverage_pct"] == cov


def test_bench_runs_on_a_small_task(small_task):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "bench/view.py", "--task", str(small_task), "--edits", "2", "--repeat", "1"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    assert "view / objective" in r.stdout and "budget: view" in r.stdout and "numba threads: 1" in r.stdout


def test_standard_configuration_opens_and_resets(small_task, tmp_path):
    from cyclopt.view.open import open_session

    s = open_session(None, task_path=small_task, out_dir=tmp_path)  # no design: the fitted standard
    std = s.design["left"]
    assert not std.tool.curved and std.n_tendons == 6
    s.edit("left", {"tendons.0.theta": "45"})
    assert s.design["left"] != std
    st = s.reset_to_standard("left")
    assert s.design["left"] == std and st["undo"]
    assert s.undo()["design"]["left"]["tendons"][0]["theta"] == pytest.approx(math.radians(45))


def test_a_run_design_with_its_study_configuration(small_task, tmp_path):
    """The issue's command: a design the run wrote, with the run's configuration: the case is found from the
    file name, the fields' bounds are the case's design space, the optimiser's problem is the case's reduced one."""
    import shutil

    from cyclopt.view.open import open_session

    text = (ROOT / "src" / "cyclopt" / "presets" / "quick.toml").read_text()
    text = text.replace('source = "synthetic-esd"', f'source = "file"\npath = "{small_task}"')
    cfg = tmp_path / "study.toml"
    cfg.write_text(text)
    design = tmp_path / "designs" / "left-double-curvature-70-mm-optimised.json"
    design.parent.mkdir()
    shutil.copy(DESIGN, design)
    s = open_session(design, config_path=cfg, out_dir=tmp_path)
    assert s.source.case == "left/double curvature, 70 mm"
    fields = {f["key"]: f for f in s.state()["fields"]["left"]}
    assert (fields["tool.length"]["lower"], fields["tool.length"]["upper"]) == pytest.approx((40.0, 140.0))
    problem, x0, _, label = s.source.optimiser("left", s.design["left"])
    assert label == "left/double curvature, 70 mm" and problem.dim == 18 and len(problem.track) <= 150
    assert s.models["left"].options.coverage_load == "measured"


def test_more_tendons_keep_the_edit_live(session):
    """n > 6: the limits of a tension miss need one LP per sample, so only every k-th sample is classified on an
    edit (said on the page); the coverage stays exact."""
    from cyclopt.view.fields import Limits, apply_changes
    from cyclopt.view.live import MAX_LP_MISSES

    model = session.models["left"]
    d = apply_changes(session.design["left"], {"n_tendons": "7", "tension.max": "8"},
                      Limits.from_space_of(session.design["left"]))
    ev = model.evaluate(d, rules=False)
    codes = np.array(ev["codes"])
    assert ev["n_covered"] == model.problem.coverage(d)[3] < ev["n_samples"] - MAX_LP_MISSES
    stride = ev["miss_stride"]
    assert stride > 1 and np.all(codes[::stride] >= 0) and np.count_nonzero(codes == -1) == len(codes) - len(codes[::stride])
    assert sum(ev["counts"].values()) == len(codes[::stride])
    assert ev["counts"]["tension_min"] + ev["counts"]["tension_max"] + ev["counts"]["tension_min_max"] <= MAX_LP_MISSES + 10
