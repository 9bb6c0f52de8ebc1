"""Assignment solvers: exact equals brute force, every solver's plans are valid, auto is strong."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.assignment import UnknownSolverError, solve, solvers
from planner.assignment.exact import ExactTooLargeError, _split_step, solve_exact
from planner.assignment.objective import objective, route_feasible, route_values
from planner.assignment.problem import Problem, random_problem
from planner.assignment.pso import decode, step
from planner.errors import MavplanError

FAST = {"pso": {"particles": 12, "iterations": 15}, "lns": {"iterations": 30}}


def brute_force(p: Problem) -> float:
    """Best profitable plan by enumerating every ordered route of every vehicle."""
    n, m = p.n_vehicles, p.n_tasks
    best = []
    for i in range(n):
        b = {0: 0.0}
        for k in range(1, m + 1):
            for perm in itertools.permutations(range(m), k):
                if route_feasible(p, i, perm):
                    v = route_values(p, i, perm)
                    if np.all(v > 0):
                        mask = sum(1 << j for j in perm)
                        b[mask] = max(b.get(mask, -math.inf), float(v.sum()))
        best.append(b)
    top = -math.inf
    for owner in itertools.product(range(n + 1), repeat=m):
        masks = [sum(1 << j for j in range(m) if owner[j] == i) for i in range(n)]
        if all(mk in best[i] for i, mk in enumerate(masks)):
            top = max(top, sum(best[i][mk] for i, mk in enumerate(masks)))
    return top


def variant(seed: int, n: int, m: int) -> Problem:
    """Random small problem; the seed switches windows, capabilities, service, return, range."""
    return random_problem(
        np.random.default_rng(seed),
        n,
        m,
        windows=seed % 2 == 0,
        capabilities=seed % 3 == 0,
        service=seed % 4 < 2,
        return_home=seed % 5 < 2,
        range_factor=[None, 1.5, 2.5][seed % 3],
    )


@pytest.mark.parametrize("seed", range(24))
def test_exact_equals_brute_force(seed: int) -> None:
    n, m = [(3, 4), (2, 5), (4, 4), (1, 5)][seed % 4]
    p = variant(seed, n, m)
    assert objective(p, solve_exact(p)) == pytest.approx(brute_force(p), abs=1e-7)


def test_split_step_sparse_and_dense_agree() -> None:
    rng = np.random.default_rng(0)
    m = 6
    f, g = rng.uniform(0, 10, 1 << m), np.full(1 << m, -np.inf)
    masks = np.unique(np.r_[0, rng.integers(1, 1 << m, 20)])
    g[masks] = rng.uniform(0, 10, len(masks))
    g[0] = 0.0
    for b in range(m):  # subset-max closures, as solve_exact builds them
        for a in (f, g):
            v = a.reshape(-1, 2, 1 << b)
            v[:, 1, :] = np.maximum(v[:, 0, :], v[:, 1, :])
    sparse, t_sparse = _split_step(f, g, masks, m)
    dense, t_dense = _split_step(f, g, masks, m, dense_limit=0)
    assert sparse == pytest.approx(dense)
    for s in range(1 << m):  # brute force, and both choices are subsets achieving it
        best = max(f[s ^ t] + g[t] for t in range(1 << m) if t & s == t)
        assert sparse[s] == pytest.approx(best)
        for t in (t_sparse[s], t_dense[s]):
            assert t & s == t and f[s ^ t] + g[t] == pytest.approx(best)


def test_exact_finds_a_detour_that_reaches_a_window_later() -> None:
    # task 1 is 100 m away but opens at 30 s; flying to task 0 first (arrive 10 s, then 20 s more)
    # is the only way to be there inside its window, since a vehicle does not wait
    p = Problem(
        speed=np.array([10.0]),
        cost_weight=np.array([0.0]),
        range=np.array([math.inf]),
        capable=np.array([[True, True]]),
        score=np.array([1.0, 50.0]),
        discount=np.zeros(2),
        window=np.array([[0.0, math.inf], [30.0, 40.0]]),
        service=np.zeros(2),
        start_dist=np.array([[100.0, 100.0]]),
        task_dist=np.array([[0.0, 200.0], [200.0, 0.0]]),
        home_dist=np.array([[100.0], [100.0]]),
        return_home=False,
    )
    assert solve_exact(p) == [[0, 1]]
    assert solve(p, "auto").objective == pytest.approx(51.0)


def test_exact_refuses_large_problems() -> None:
    p = random_problem(np.random.default_rng(0), 3, 20)
    with pytest.raises(ExactTooLargeError, match="at most"):
        solve(p, "exact")
    assert issubclass(ExactTooLargeError, MavplanError)


def test_exact_paper_size_is_fast_enough() -> None:
    # exact's own size test admits the paper's 4 x 12 and solves it without giving up (its
    # speed, 2 s target, is measured in benchmarks/assign.py, not asserted on a busy machine)
    from planner.assignment.exact import fast_enough

    p = random_problem(np.random.default_rng(7), 4, 12)
    assert fast_enough(p)
    assert solve(p, "exact").objective >= solve(p, "greedy").objective - 1e-9


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 3),
    m=st.integers(0, 7),
    solver=st.sampled_from(sorted(solvers())),
)
def test_every_solver_returns_a_valid_profitable_plan(
    seed: int, n: int, m: int, solver: str
) -> None:
    p = variant(seed, n, m)
    a = solve(p, solver, seed=seed, **FAST.get(solver, {}))
    assert len(a.routes) == n
    flat = [j for r in a.routes for j in r]
    assert len(flat) == len(set(flat))  # no task twice
    for i, r in enumerate(a.routes):
        assert route_feasible(p, i, r)  # range and reachability
        assert np.all(route_values(p, i, r) > 0)  # nothing assigned at a loss
    assert a.objective == pytest.approx(objective(p, a.routes))
    assert set(a.unassigned) == set(range(m)) - set(flat)
    assert a.solver == solver and a.seed == seed


@pytest.mark.parametrize("seed", range(6))
def test_auto_and_lns_at_least_greedy(seed: int) -> None:
    for n, m in ((3, 9), (4, 25)):
        p = variant(seed, n, m)
        greedy = solve(p, "greedy").objective
        assert solve(p, "lns", iterations=40).objective >= greedy - 1e-9
        if m <= 12:
            assert solve(p, "auto").objective >= greedy - 1e-9


def test_same_seed_same_plan() -> None:
    p = variant(4, 4, 30)
    for solver, opts in (("pso", FAST["pso"]), ("lns", FAST["lns"])):
        a = solve(p, solver, seed=3, **opts)
        b = solve(p, solver, seed=3, **opts)
        assert a.routes == b.routes and a.objective == b.objective


def test_unknown_solver_lists_the_names() -> None:
    p = variant(1, 2, 3)
    with pytest.raises(UnknownSolverError) as err:
        solve(p, "simplex")
    assert "'simplex'" in str(err.value)
    # every registered solver is offered, in the registry's order, and nothing else
    offered = str(err.value).split("choose one of: ", 1)[1].split(", ")
    assert offered == list(solvers()) and {"auto", "exact", "greedy", "pso"} <= set(offered)
    assert issubclass(UnknownSolverError, MavplanError)


def test_unassigned_reasons() -> None:
    inf = math.inf
    legs = np.full((6, 6), 100.0) - 100.0 * np.eye(6)
    legs[:, 2] = legs[2, :] = inf  # task 2 is unreachable from anywhere
    legs[2, 2] = 0.0
    legs[:, 3] = legs[3, :] = 2000.0  # and task 3 far from everything
    legs[3, 3] = 0.0
    p = Problem(
        speed=np.array([10.0]),
        cost_weight=np.array([0.1]),
        range=np.array([1000.0]),
        # 0: fine, 1: no capable vehicle, 2: unreachable, 3: too far for the range,
        # 4: its window closes before anyone can arrive, 5: worth less than it costs
        capable=np.array([[True, False, True, True, True, True]]),
        score=np.array([10.0, 10.0, 10.0, 10.0, 10.0, 0.5]),
        discount=np.zeros(6),
        window=np.array([[0, inf], [0, inf], [0, inf], [0, inf], [0, 5.0], [0, inf]]),
        service=np.zeros(6),
        start_dist=np.array([[10.0, 10.0, inf, 2000.0, 100.0, 100.0]]),
        task_dist=legs,
        home_dist=np.full((6, 1), 100.0),
        return_home=False,
    )
    for solver in solvers():
        a = solve(p, solver, **FAST.get(solver, {}))
        assert a.routes == ((0,),)
        assert a.unassigned == {
            1: "no capable vehicle",
            2: "unreachable",
            3: "range",
            4: "outside its time window for every vehicle",
            5: "not profitable",
        }


def test_pso_update_is_equations_2_and_3() -> None:
    x, v = np.array([1.0, 2.0]), np.array([0.5, -0.5])
    p_n, p_g = np.array([2.0, 0.0]), np.array([3.0, 3.0])
    r1, r2 = np.array([0.5, 1.0]), np.array([0.25, 0.0])
    x2, v2 = step(x, v, p_n, p_g, r1, r2, omega=0.8, c1=2.0, c2=1.0)
    # v = 0.8 v + 2 r1 (p_n - x) + 1 r2 (p_g - x); x = x + v
    expected_v = np.array([0.4 + 1.0 + 0.5, -0.4 - 4.0 + 0.0])
    assert v2 == pytest.approx(expected_v)
    assert x2 == pytest.approx(x + expected_v)


def test_pso_decoding_argmax_threshold_and_descending_order() -> None:
    p = random_problem(np.random.default_rng(2), 2, 4)
    # task 0 -> vehicle 1 (0.9), 1 -> vehicle 0 (0.8), 2 -> unassigned (max 0.3 < 0.5),
    # 3 -> vehicle 0 (0.95): vehicle 0 visits 3 then 1 (descending x)
    x = np.array([[[0.1, 0.8, 0.3, 0.95], [0.9, 0.2, 0.1, 0.6]]])
    fit, routes = decode(p, x)
    flown = [[int(j) for j in r if j >= 0] for r in routes[0]]
    assert flown == [[3, 1], [0]]
    assert fit[0] == pytest.approx(objective(p, flown))
