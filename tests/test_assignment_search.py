"""The assignment layer's search: registry, time limit, ALNS operators, set partitioning, bound."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.cli import main
from planner.assignment import budget, help_text, lns, registry, solve, solvers
from planner.assignment.budget import TimeLimitError, check_time_limit
from planner.assignment.greedy import empty_routes, recreate
from planner.assignment.insertion import _later_change, _later_change_direct, evaluate
from planner.assignment.objective import check_plan, objective
from planner.assignment.partition import RoutePool, best_partition
from planner.assignment.problem import random_problem
from planner.assignment.removal import OPERATORS

TINY = Path(__file__).resolve().parents[1] / "missions" / "tiny-2x4.yaml"


def problem(seed: int, n: int = 4, m: int = 40, **kw):
    return random_problem(np.random.default_rng(seed), n, m, **kw)


def test_help_and_unknown_solver_error_are_derived_from_the_registry() -> None:
    text = help_text()
    for s in solvers().values():
        assert f"{s.name}: {s.help}" in text
    assert next(iter(solvers())) == "auto"  # the default first
    with pytest.raises(registry.UnknownSolverError) as err:
        registry.get("nope")
    assert str(err.value).endswith("choose one of: " + ", ".join(solvers()))
    # the CLI shows the same text (click wraps it: compare without whitespace)
    out = CliRunner().invoke(main, ["plan", "--help"]).output
    assert "".join(text.split()) in "".join(out.split())


def test_a_registered_solver_is_offered_and_callable() -> None:
    @registry.register("test-null", "assigns nothing", rank=99)
    def null(problem, *, seed=0, **options):
        return registry.Solution([[] for _ in range(problem.n_vehicles)])

    try:
        solvers.cache_clear()
        assert "test-null: assigns nothing" in help_text()
        a = solve(problem(0), "test-null")
        assert a.objective == 0.0 and a.time_limit_s is None
    finally:
        registry._REGISTERED.pop("test-null")
        solvers.cache_clear()
    assert "test-null" not in help_text()


@pytest.mark.parametrize("bad", [0, -1, math.nan, math.inf, 1e9])
def test_time_limit_must_be_positive_and_finite(bad: float) -> None:
    with pytest.raises(TimeLimitError):
        check_time_limit(bad)
    with pytest.raises(TimeLimitError):
        solve(problem(0), "auto", time_limit_s=bad)
    assert check_time_limit(2) == 2.0


@pytest.mark.parametrize("bad", ["0", "-3", "nan", "inf", "soon"])
def test_cli_time_limit_is_a_usage_error(tmp_path: Path, bad: str) -> None:
    out = tmp_path / "o"
    result = CliRunner().invoke(main, ["plan", str(TINY), "--out", str(out), "--time-limit", bad])
    assert result.exit_code == 2, result.output
    assert "--time-limit" in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_cli_time_limit_is_recorded_in_plan_json(tmp_path: Path) -> None:
    import json

    out = tmp_path / "o"
    result = CliRunner().invoke(main, ["plan", str(TINY), "--out", str(out), "--time-limit", "3"])
    assert result.exit_code == 0, result.output
    solver = json.loads((out / "plan.json").read_text())["solver"]
    assert solver["time_limit_s"] == 3.0
    assert solver["bound_kind"] == "exact" or solver["objective"] <= solver["bound"] + 1e-9


def test_same_seed_and_budget_same_plan_and_same_work() -> None:
    p = problem(3, 5, 60, windows=True)
    used = []
    plans = []
    for _ in range(2):
        u0 = budget.meter.used
        plans.append(solve(p, "auto", seed=5, time_limit_s=0.3))
        used.append(budget.meter.used - u0)
    assert plans[0] == plans[1] and used[0] == used[1]


def test_a_larger_budget_does_more_work() -> None:
    p = problem(4, 5, 80)
    work = []
    for limit in (0.05, 0.4):
        u0 = budget.meter.used
        lns.solve_lns(p, seed=1, time_limit_s=limit, partition=False)
        work.append(budget.meter.used - u0)
    assert work[1] > work[0]


@pytest.mark.parametrize("seed", range(4))
def test_auto_never_below_greedy_and_within_its_bound(seed: int) -> None:
    p = problem(seed, 4, 50, windows=seed % 2 == 1, capabilities=seed % 2 == 1)
    greedy = solve(p, "greedy")
    auto = solve(p, "auto", seed=seed, time_limit_s=0.3)
    assert auto.objective >= greedy.objective - 1e-9
    assert auto.bound_kind == "upper" and auto.objective <= auto.bound + 1e-9
    assert greedy.objective <= greedy.bound + 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_lns_reaches_no_more_than_the_exact_optimum(seed: int) -> None:
    p = problem(seed, 3, 10, windows=seed == 1)
    exact = solve(p, "exact")
    assert exact.bound_kind == "exact" and exact.bound == exact.objective
    assert solve(p, "auto").objective == pytest.approx(exact.objective, abs=1e-9)
    assert solve(p, "auto").bound_kind == "exact"
    lns_plan = solve(p, "lns", seed=seed, time_limit_s=0.2)
    assert lns_plan.objective <= exact.objective + 1e-9
    assert lns_plan.bound >= exact.objective - 1e-9  # the upper bound holds the optimum


def test_no_bound_where_the_value_is_not_monotone() -> None:
    p = problem(1, 3, 30)
    p = replace(p, discount=np.full(p.n_tasks, -1e-5))
    a = solve(p, "greedy")
    assert a.bound is None and a.bound_kind == "none"


def test_set_partitioning_picks_the_best_valid_combination() -> None:
    p = problem(2, 3, 12)
    rng = np.random.default_rng(0)
    pool = RoutePool(p.n_vehicles)
    columns = []
    for _ in range(60):  # random profitable routes of every vehicle
        i = int(rng.integers(p.n_vehicles))
        r = evaluate(p, i, rng.choice(p.n_tasks, int(rng.integers(1, 4)), replace=False))
        if r.feasible:
            plan = [evaluate(p, k, []) for k in range(p.n_vehicles)]
            plan[i] = r
            pool.add_plan(plan)
            columns.append((i, tuple(r.tasks.tolist()), r.value))
    incumbent = empty_routes(p)
    best = best_partition(p, pool, incumbent)
    check_plan(p, [r.tasks.tolist() for r in best])
    value = objective(p, [r.tasks.tolist() for r in best])
    # brute force over the pool: one route (or none) per vehicle, tasks disjoint
    per = [[(), *sorted({c[1] for c in columns if c[0] == i})] for i in range(p.n_vehicles)]
    brute = 0.0
    for combo in itertools.product(*per):
        tasks = [j for r in combo for j in r]
        if len(tasks) == len(set(tasks)):
            brute = max(brute, sum(evaluate(p, i, list(r)).value for i, r in enumerate(combo)))
    assert value == pytest.approx(brute, rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_later_task_deltas_equal_the_direct_evaluation(seed: int) -> None:
    p = problem(seed, 2, 30, windows=True, service=True)
    rng = np.random.default_rng(seed)
    routes = recreate(p, empty_routes(p), np.arange(p.n_tasks))
    for i, r in enumerate(routes):
        if len(r.tasks) < 3:
            continue
        shift = rng.uniform(-200, 3000, (7, len(r.tasks) - 1))
        fast, ok_fast = _later_change(p, i, r, shift)
        slow, ok_slow = _later_change_direct(p, i, r, shift)
        assert np.array_equal(ok_fast, ok_slow)
        assert np.allclose(fast[ok_fast], slow[ok_slow], rtol=1e-9, atol=1e-7)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    op=st.sampled_from(sorted(OPERATORS)),
    q=st.integers(1, 12),
    hard=st.booleans(),
)
def test_removal_and_reinsertion_keep_every_route_feasible(seed, op, q, hard) -> None:
    p = problem(seed % 50, 3, 25, windows=hard, capabilities=hard, return_home=hard)
    rng = np.random.default_rng(seed)
    current = recreate(p, empty_routes(p), np.arange(p.n_tasks))
    removed = OPERATORS[op](p, current, q, rng)
    assigned = {int(j) for r in current for j in r.tasks}
    assert set(removed.tolist()) <= assigned and len(set(removed.tolist())) == len(removed)
    trial = lns.ruin_recreate(p, current, removed, int(rng.integers(1, 4)), rng, q_max=12)
    assert all(r.feasible for r in trial)
    value = objective(p, [r.tasks.tolist() for r in trial])  # raises for an invalid plan
    assert value == pytest.approx(sum(r.value for r in trial))


@pytest.mark.parametrize("seed", range(6))
def test_batched_insertion_gains_equal_the_per_route_ones(seed: int) -> None:
    from planner.assignment.insertion import clean, insertion_gains, insertion_gains_many

    kw = {"windows": seed % 2 == 0, "service": seed % 3 == 0, "return_home": seed % 2 == 1}
    p = problem(seed, 4, 30, range_factor=3.0 if seed % 3 == 1 else None, **kw)
    rng = np.random.default_rng(seed)
    routes = recreate(p, empty_routes(p), np.arange(p.n_tasks))
    # thin the routes (one left empty) so that there are candidates and positions everywhere
    routes = [clean(p, i, r.tasks[:: 2 + (i % 2)] if i else []) for i, r in enumerate(routes)]
    assigned = np.concatenate([r.tasks for r in routes])
    cand = np.setdiff1d(np.arange(p.n_tasks), assigned)
    allowed = rng.random((p.n_vehicles, len(cand))) < 0.8
    gains, _ = insertion_gains_many(p, routes, np.arange(p.n_vehicles), cand, allowed)
    for i, r in enumerate(routes):
        one, _ = insertion_gains(p, i, r, cand)
        one = np.where(allowed[i], one, -np.inf)
        assert np.array_equal(np.isfinite(one), np.isfinite(gains[i]))
        assert np.allclose(one[np.isfinite(one)], gains[i][np.isfinite(one)], rtol=1e-9, atol=1e-7)
