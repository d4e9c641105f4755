"""A configuration reproduces its run (issue 26): the resolved configuration, ``max_samples``,
``--resume`` on nothing, and a baseline that is not the seed's."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.study.config import ConfigError, load_config, load_preset
from studyfiles import OPTIMISER, study_toml, write_task

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]

#: One case on a small task-space file: a run of seconds. Keys it does not give come from the preset,
#: among them ones the presets set differently (the full preset's portfolio of three starts,
#: its baseline budget): exactly what a resolved file must not take from the preset again.
TINY = study_toml(name="reproduce", export_parts=False, optimiser=dict(OPTIMISER, max_evals=90),
                  bimanual={"enabled": False})


@pytest.fixture()
def study(tmp_path):
    data = tmp_path / "study"
    data.mkdir()
    write_task(data)
    (data / "study.toml").write_text(TINY)
    return data / "study.toml"


def _compare():
    spec = importlib.util.spec_from_file_location("compare_runs", ROOT / "bench" / "compare_runs.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.compare


# ------------------------------------------------------------------ the resolved configuration
@pytest.mark.parametrize("preset", ["quick", "full"])
def test_optimise_of_the_resolved_configuration_reproduces_the_run(study, tmp_path, preset):
    first, second = tmp_path / "first", tmp_path / "second"
    r = runner.invoke(app, ["optimise", str(study), "--preset", preset, "--out", str(first), "--no-report"])
    assert r.exit_code == 0, r.output
    resolved = first / "config.resolved.toml"
    # Loaded over the other preset, the resolved file is still the run's configuration (the full preset
    # used to fill its unset keys: one start became three).
    other = load_preset("full" if preset == "quick" else "quick")
    assert load_config(resolved, base=other) == load_config(study, base=load_preset(preset))
    # As a new user would: no --preset (the default, full), another folder.
    r = runner.invoke(app, ["optimise", str(resolved), "--out", str(second), "--no-report"])
    assert r.exit_code == 0, r.output
    assert _compare()(first, second) == []
    assert (second / "config.resolved.toml").read_text() == resolved.read_text()


def test_the_resolved_file_names_its_unset_keys_and_refuses_a_bad_marker(tmp_path):
    from cyclopt.study.config import dump_config

    path = dump_config(load_preset("quick"), tmp_path / "c.toml")
    text = path.read_text()
    assert "resolved = true" in text and "optimiser.portfolio" in text and "baseline_max_evals" in text
    path.write_text(text.replace("resolved = true", 'resolved = "yes"'))
    with pytest.raises(ConfigError, match="resolved: must be true or false"):
        load_config(path, base=load_preset("full"))


# ------------------------------------------------------------------ max_samples
def test_max_samples_below_the_voxel_floor_is_honoured_and_below_the_minimum_refused():
    from cyclopt.study.build import reduce_for_optimisation

    rng = np.random.default_rng(3)
    n = 3000  # the top 1 % of loads alone is 30 samples, with the extremes about 50: the old floor
    tr = Track(np.arange(n) / 120, 0.12 + 0.01 * rng.standard_normal((n, 3)), np.tile(np.eye(3), (n, 1, 1)),
               rng.standard_normal((n, 3)))
    ts = TaskSpace({"left": tr})
    assert len(reduce_for_optimisation(ts, 35)["left"]) == 35  # was silently raised to the floor
    assert len(reduce_for_optimisation(ts, 2000)["left"]) <= 2000
    with pytest.raises(ConfigError, match=r"task.max_samples = 3: .*set task.max_samples to at least (\d+)") as exc:
        reduce_for_optimisation(ts, 3)
    minimum = int(str(exc.value).rsplit(" ", 1)[1])
    assert len(reduce_for_optimisation(ts, minimum)["left"]) == minimum


def test_a_max_samples_that_cannot_be_honoured_is_exit_2_naming_the_minimum(study, tmp_path):
    study.write_text(TINY.replace("max_samples = 40", "max_samples = 2"))
    r = runner.invoke(app, ["optimise", str(study), "--preset", "quick", "--out", str(tmp_path / "o"),
                            "--no-report"])
    assert r.exit_code == 2, r.output
    assert "task.max_samples = 2" in r.output and "at least" in r.output and "Traceback" not in r.output


# ------------------------------------------------------------------ --resume on nothing
@pytest.mark.parametrize("verb", ["optimise", "run"])
def test_resume_on_a_folder_with_nothing_to_resume_is_an_error_naming_it(study, tmp_path, verb):
    missing, empty = tmp_path / "missing", tmp_path / "empty"
    empty.mkdir()
    for out in (missing, empty):
        args = ["optimise", str(study)] if verb == "optimise" else ["run", "--quick"]
        r = runner.invoke(app, [*args, "--resume", "--out", str(out), "--no-report"])
        assert r.exit_code == 2, r.output
        assert str(out) in r.output and "nothing to resume" in r.output
    assert not missing.exists() and not any(empty.iterdir())  # no fresh run started


# ------------------------------------------------------------------ a baseline that is not the seed's
def test_a_study_that_changes_the_seed_set_up_labels_the_baseline_its_own(tmp_path):
    from cyclopt.report.example import example_results
    from cyclopt.report.html import render_report
    from cyclopt.report.schema import validate_results
    from cyclopt.study.build import baseline_differences
    from cyclopt.report.text import format_tables
    from cyclopt.study.casejobs import _paper_columns

    quick = load_preset("quick")
    assert baseline_differences(quick) == [] and _paper_columns(baseline_differences(quick)) == {}
    seven = quick.model_copy(update={"design": quick.design.model_copy(update={"n_tendons": 7}),
                                     "tension_max_N": 80.0})
    differs = baseline_differences(seven)
    assert differs == ["7 tendons (the seed: 6)", "tensions 1-80 N (the seed: 1-60 N)"]
    data = example_results(0, cases=1, study=False).model_dump(mode="json")
    seed_table = format_tables(validate_results(data))
    assert "Baseline (seed §II-C)" in seed_table and "34.23" in seed_table
    data["baseline"].update(_paper_columns(differs))
    res = validate_results(data)
    assert res.baseline is not None and res.baseline.seed_ratio is None
    table = format_tables(res)
    assert "this study's own set-up (7 tendons (the seed: 6); tensions 1-80 N" in table and "not the seed's" in table
    assert "34.23" not in table and "48.18" not in table
    html = render_report(res)
    assert "Baseline (this study&#x27;s own set-up)" in html or "Baseline (this study's own set-up)" in html
    assert "Baseline comparison (seed §II-C)" not in html
