"""The frozen per-run plan (issue 26): the configuration translated once; the jobs see the plan only."""

from __future__ import annotations

import dataclasses
import functools
import pickle

import grimp
import numpy as np
import pytest

from cyclopt.study.build import rng_seed_for
from cyclopt.study.config import ConfigError, config_from_dict, load_preset, merge_config
from cyclopt.study.plan import BaselinePlan, CasePlan, plan_run
from cyclopt.study.verify import first_round_evals

#: The modules of the jobs: none of them reads the study configuration.
JOBS = ("cyclopt.study.casejobs", "cyclopt.study.caseruns", "cyclopt.study.verify", "cyclopt.study.bimanual")


def test_the_jobs_do_not_import_the_configuration():
    g = grimp.build_graph("cyclopt")
    for m in JOBS:
        assert not g.direct_import_exists(importer=m, imported="cyclopt.study.config"), m


def test_the_plan_holds_each_jobs_starts_seeds_and_budgets():
    full = load_preset("full")
    plan = plan_run(full)
    assert isinstance(plan.jobs[0], BaselinePlan) and all(isinstance(j, CasePlan) for j in plan.jobs[1:])
    case = plan.cases[0]
    o = case.optimiser
    assert case.label == f"{case.instrument}/{case.case.name}" and o.rng_seed == rng_seed_for(full.optimiser.seed, case.label)
    # the preset's portfolio: one start per method, each with its own seed, the first round's budget each
    assert [s.method for s in o.starts] == list(full.optimiser.portfolio or [])
    assert [s.rng_seed for s in o.starts] == [o.rng_seed + 1000 * k for k in range(len(o.starts))]
    assert {s.max_evals for s in o.starts} == {first_round_evals(full.optimiser.max_evals)}
    # each method's options from its own table
    assert o.options["cma-es"]["restarts"] == full.optimiser.cma_es.restarts == 9
    assert o.options["hybrid"]["swarm_size"] == full.optimiser.hybrid.swarm_size
    baseline = plan.baseline
    assert baseline is not None and baseline.optimiser.max_evals == (full.baseline_max_evals or full.optimiser.max_evals)
    # one bimanual budget: [bimanual] max_evals
    assert plan.bimanual.enabled and plan.bimanual.max_evals == full.bimanual.max_evals
    assert [j.case.name for j in plan.bimanual.joint] == full.bimanual.joint_cases
    # frozen, and it travels to the job workers
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.label = "other"  # type: ignore[misc]
    again = pickle.loads(pickle.dumps(plan))
    assert [j.label for j in again.jobs] == [j.label for j in plan.jobs]


def test_a_study_with_its_own_baseline_set_up_says_so_in_the_plan():
    quick = load_preset("quick")
    assert plan_run(quick).baseline.differs_from_paper == ()  # type: ignore[union-attr]
    seven = quick.model_copy(update={"design": quick.design.model_copy(update={"n_tendons": 7})})
    assert "7 tendons (the seed: 6)" in plan_run(seven).baseline.differs_from_paper  # type: ignore[union-attr]


@pytest.mark.parametrize("old, new", [("swarm_size", r"\[optimiser\.hybrid\] swarm_size"),
                                      ("cma_restarts", r"\[optimiser\.cma-es\] restarts")])
def test_a_flat_optimiser_option_is_refused_naming_its_table(old, new):
    data = merge_config(load_preset("quick").model_dump(), {"optimiser": {old: 3}})
    with pytest.raises(ConfigError, match=rf"optimiser.*{old} is now {new}"):
        config_from_dict(data, "old.toml")


def test_a_method_table_is_validated_by_the_optimisers_own_model():
    data = merge_config(load_preset("quick").model_dump(by_alias=True), {"optimiser": {"cma-es": {"sigma0": 2.0}}})
    with pytest.raises(ConfigError, match=r"optimiser\.cma-es\.sigma0"):
        config_from_dict(data, "bad.toml")
    data = merge_config(load_preset("quick").model_dump(by_alias=True), {"optimiser": {"hybrid": {"swarm": 9}}})
    with pytest.raises(ConfigError, match=r"optimiser\.hybrid\.swarm"):
        config_from_dict(data, "bad.toml")


def test_a_files_method_table_goes_onto_the_presets(tmp_path):
    from cyclopt.study.config import load_config

    path = tmp_path / "s.toml"
    path.write_text('[optimiser]\nmax_evals = 100\n[optimiser.cma-es]\nsigma0 = 0.2\n')
    o = load_config(path, base=load_preset("full")).optimiser
    assert (o.cma_es.sigma0, o.cma_es.restarts) == (0.2, 9)  # the file's key, the preset's others
    path.write_text('[optimiser]\nmax_evals = 100\ncma-es.restarts = 3\nhybrid.swarm_size = 12\n')
    o = load_config(path, base=load_preset("full")).optimiser
    assert (o.cma_es.restarts, o.hybrid.swarm_size, o.hybrid.pfo) == (3, 12, True)


def _reachable(obj, seen=None):
    """Every object reachable from ``obj`` through dataclass fields, pydantic fields, mappings, sequences,
    partials, bound methods and closures (what a job that holds ``obj`` can reach)."""
    import types

    from pydantic import BaseModel

    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, (str, bytes, int, float, bool, type(None))):
        return
    seen.add(id(obj))
    yield obj
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        parts = [getattr(obj, f.name) for f in dataclasses.fields(obj)]
    elif isinstance(obj, BaseModel):
        parts = [getattr(obj, k) for k in type(obj).model_fields]
    elif isinstance(obj, dict):
        parts = [*obj.keys(), *obj.values()]
    elif isinstance(obj, (list, tuple, set, frozenset)):
        parts = list(obj)
    elif isinstance(obj, functools.partial):
        parts = [obj.func, *obj.args, *obj.keywords.values()]
    elif isinstance(obj, (type, types.ModuleType, types.BuiltinFunctionType)):
        parts = []
    elif isinstance(obj, (types.FunctionType, types.MethodType)):
        parts = [getattr(obj, "__self__", None), *[c.cell_contents for c in (getattr(obj, "__closure__", None) or ())]]
    else:
        parts = list(vars(obj).values()) if hasattr(obj, "__dict__") else []
    for p in parts:
        yield from _reachable(p, seen)


def test_no_configuration_is_reachable_from_the_plan():
    from cyclopt.study.build import BaselineProblemPlan, CaseProblemPlan, StandardFitPlan
    from cyclopt.study.config import StudyBase

    plan = plan_run(load_preset("full"))
    seen = list(_reachable(plan))
    assert not [type(o).__name__ for o in seen if isinstance(o, StudyBase)]
    # what the walk went through: the problems' plans, not a callable with the configuration bound
    kinds = {type(o) for o in seen}
    assert {CaseProblemPlan, BaselineProblemPlan, StandardFitPlan} <= kinds
    assert not [o for o in seen if isinstance(o, functools.partial)]
    case = plan.cases[0]
    want = design_space_of(case)
    assert (case.build.space.curvature, case.build.space.bowel_diameter) == (want.curvature, want.bowel_diameter)
    assert np.array_equal(case.build.space.lower, want.lower) and np.array_equal(case.build.space.upper, want.upper)
    assert case.build.options.position_weight > 0
    assert case.build.full_options.position_weight == 0.0
    assert case.build.standard.l_att == tuple(v / 1000 for v in load_preset("full").standard.l_att_mm)


def test_the_walk_finds_a_bound_configuration():
    # the check above could fail: a partial with the configuration bound, as CasePlan.problems once was
    from cyclopt.study.config import StudyBase

    cfg = load_preset("quick")
    holder = {"problems": functools.partial(dict, cfg), "later": lambda: cfg}
    assert any(isinstance(o, StudyBase) for o in _reachable(holder))


def design_space_of(case):
    from cyclopt.study.build import design_space

    return design_space(load_preset("full"), case.case)
