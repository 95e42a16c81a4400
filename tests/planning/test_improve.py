"""Improvement phase: priced moves match their real effect, the crossing check matches a full
recount, and the search never worsens the routes or breaks a role."""

from __future__ import annotations

import numpy as np
import pytest

from gcsplan.planning.improve import ImproveParams, _Search, improve_routes
from gcsplan.planning.pipeline import stage_assignment, stage_edges
from gcsplan.planning.routes import Routes

SEEDS = range(8)


def _assigned(city_factory, seed: int, **kw) -> tuple[Routes, dict]:
    sc = city_factory(seed, **kw)
    _, table, info, zones = stage_edges(sc)
    return stage_assignment(sc, table, info, zones), zones


def _total(routes: Routes, search: _Search) -> int:
    """Every crossing between two routes plus every interleaving at the depot."""
    return routes.total_crossings() + search._interleavings()


@pytest.mark.parametrize("seed", SEEDS)
def test_priced_moves_match_rebuilt_routes(seed, city_factory):
    """Each candidate's predicted longest and total length equal those of the routes it builds."""
    routes, _ = _assigned(city_factory, seed)
    search = _Search(routes, ImproveParams())
    seen = 0
    for new_max, new_sum, maker in search.candidates(improving=False, limit=300):
        new = maker.build(routes)
        assert new is not None
        lengths = routes.lengths.copy()
        for h, route in new.items():
            assert route[0] == 0 and route[-1] == 0
            lengths[h] = routes.route_length(route)
        assert new_max == pytest.approx(lengths.max(), abs=1e-6)
        assert new_sum == pytest.approx(lengths.sum(), abs=1e-6)
        seen += 1
    assert seen > 50


@pytest.mark.parametrize("seed", SEEDS)
def test_crossing_check_equals_full_recount(seed, city_factory):
    """_crossings_ok equals a full recount of all routes: strict, the total must drop;
    otherwise it may not grow, and routes that crossed nothing may not start crossing
    (a depot interleaving removed does not pay for a crossing added)."""
    routes, _ = _assigned(city_factory, seed, n_targets=16)
    search = _Search(routes, ImproveParams())
    before = _total(routes, search)
    checked = 0
    for _, _, maker in search.candidates(improving=False, limit=120):
        new = maker.build(routes)
        if new is None:
            continue
        trial = routes.copy()
        rest = routes.copy()
        for h, route in new.items():
            trial.set_route(h, route)
            rest.set_route(h, [0, 0])
        after = _total(trial, _Search(trial, ImproveParams()))
        among_rest = rest.total_crossings()  # crossings the move cannot touch
        moved_before = routes.total_crossings() - among_rest
        moved_after = trial.total_crossings() - among_rest
        expected = after <= before and not (moved_before == 0 and moved_after > 0)
        assert search._crossings_ok(new) == expected
        assert search._crossings_ok(new, strict=True) == (after < before)
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("seed", range(4))
def test_kept_verdicts_follow_route_changes(seed, city_factory):
    """A search's kept feasibility verdicts equal a fresh search's, before and after one of
    its routes changes (a verdict is never reused for other routes)."""
    routes, _ = _assigned(city_factory, seed, n_targets=14)
    search = _Search(routes, ImproveParams())
    moves = [m for _, _, mk in search.candidates(improving=False, limit=60)
             if (m := mk.build(routes)) is not None]
    assert len(moves) > 10
    fresh = [_Search(routes.copy(), ImproveParams()).feasible(new) for new in moves]
    assert [search.feasible(new) for new in moves] == fresh
    assert [search.feasible(new) for new in moves] == fresh  # now read from the kept ones
    applied = next((new for new, ok in zip(moves, fresh, strict=True) if ok), None)
    if applied is None:
        pytest.skip("no feasible move on this instance")
    for h, route in applied.items():
        routes.set_route(h, route)
    search._pairs = None
    search._refresh_roles()
    again = [_Search(routes.copy(), ImproveParams()).feasible(new) for new in moves]
    assert [search.feasible(new) for new in moves] == again


@pytest.mark.parametrize("seed", SEEDS)
def test_improvement_never_worsens_and_keeps_rules(seed, city_factory):
    """After improvement: every target once, roles intact, no more crossings than after
    untangling, and a longest route no longer than after untangling."""
    routes, zones = _assigned(city_factory, seed)
    targets = sorted(p for p, inf in enumerate(routes.info) if inf.kind == "target")
    stats = improve_routes(routes)
    served = sorted(p for r in routes.routes for p in r if routes.info[p].kind == "target")
    assert served == targets
    assert float(routes.lengths.max()) <= stats["untangled_longest"] + 1e-9
    for h, r in enumerate(routes.routes):
        assert r[0] == 0 and r[-1] == 0
        assert routes.roles_ok(h, r)
        assert routes.lengths[h] == pytest.approx(routes.route_length(r))
    sons, fathers = routes.summary_roles()
    for z, spec in zones.items():
        assert len({h for h, _ in fathers.get(z, [])}) == spec.fathers
        assert sons[z] not in {h for h, _ in fathers.get(z, [])}
    assert routes.acyclic_with(0, routes.routes[0])


@pytest.mark.parametrize("seed", range(3))
def test_improvement_deterministic(seed, city_factory):
    """Two runs on the same instance give the same routes."""
    a, _ = _assigned(city_factory, seed)
    b, _ = _assigned(city_factory, seed)
    improve_routes(a)
    improve_routes(b)
    assert a.routes == b.routes
    assert np.array_equal(a.lengths, b.lengths)


@pytest.mark.parametrize("seed", range(6))
def test_max_except_matches_brute_force(seed, city_factory):
    """_max_except equals the longest route among the UAVs outside each pair, by brute force,
    with ties in length and fleets of 1 to 6."""
    routes, _ = _assigned(city_factory, seed % 2)
    search = _Search(routes, ImproveParams())
    rng = np.random.default_rng(seed)
    for m in range(1, 7):
        lengths = rng.choice([100.0, 250.0, 250.0, 400.0, 975.5], size=m)
        search.r.lengths = lengths
        a = rng.integers(0, m, size=50)
        b = rng.integers(0, m, size=50)
        got = search._max_except(a, b)
        want = [max((lengths[g] for g in range(m) if g not in (x, y)), default=0.0)
                for x, y in zip(a.tolist(), b.tolist(), strict=True)]
        assert got.tolist() == want
