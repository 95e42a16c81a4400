"""Insertion assignment: the lazy crossing counts choose what counting everything would, eq. 2
in one call equals it one by one, and the routes keep the paper's rules."""

from __future__ import annotations

import numpy as np
import pytest

from gcsplan.planning.assignment import _best_per_uav, _Candidate, _eq2_costs, eq2_cost
from gcsplan.planning.fathers import _lazy_counts
from gcsplan.planning.pipeline import stage_assignment, stage_edges
from gcsplan.planning.routes import Routes

SEEDS = range(8)


def _assigned(city_factory, seed: int, **kw) -> tuple[Routes, dict]:
    sc = city_factory(seed, **kw)
    _, table, info, zones = stage_edges(sc)
    return stage_assignment(sc, table, info, zones), zones


def _exhaustive_best(routes: Routes, p: int, positions: dict[int, list[int]]) -> dict[int, tuple]:
    """Per UAV, the least (crossings, increase, position), every insertion counted alone."""
    d = routes.table.lengths
    best: dict[int, tuple] = {}
    for h, poss in positions.items():
        r = routes.routes[h]
        for k in sorted(set(poss)):
            inc = float(d[r[k - 1], p] + d[p, r[k]] - d[r[k - 1], r[k]])
            n = routes.crossings([(r[k - 1], p), (p, r[k])], h)
            if h not in best or (n, inc, k) < best[h]:
                best[h] = (n, inc, k)
    return best


@pytest.mark.parametrize("seed", SEEDS)
def test_best_insertion_equals_exhaustive_count(seed, city_factory):
    """For every free target taken out of its route, the best insertion per UAV is the one an
    exhaustive count of every open position gives."""
    routes, _ = _assigned(city_factory, seed, n_targets=14)
    for h0, r0 in enumerate([list(r) for r in routes.routes]):
        for p in r0[1:-1]:
            if routes.info[p].kind != "target" or routes.info[p].zone is not None:
                continue
            trial = routes.copy()
            trial.set_route(h0, [w for w in r0 if w != p])
            positions = {h: trial.open_gaps(r) for h, r in enumerate(trial.routes)}
            got = _best_per_uav(trial, p, positions)
            want = _exhaustive_best(trial, p, positions)
            assert [c.uav for c in got] == list(want)
            for c in got:
                assert (c.crossings, c.increase, c.pos) == want[c.uav]


@pytest.mark.parametrize("seed", range(20))
def test_eq2_costs_equal_one_by_one(seed):
    """The batched eq. 2 equals eq2_cost candidate by candidate, to the last bit."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 25))
    lengths = rng.uniform(0.0, 3000.0, m)
    pool = [_Candidate(int(rng.integers(m)), 1, float(rng.uniform(0, 400)), 0)
            for _ in range(int(rng.integers(1, 12)))]
    alpha = float(rng.uniform(0.1, 3.0))
    got = _eq2_costs(lengths, pool, alpha)
    want = [eq2_cost(lengths, c.uav, c.increase, alpha) for c in pool]
    assert got.tolist() == want


@pytest.mark.parametrize("seed", range(20))
def test_lazy_father_counts_keep_each_best(seed):
    """Counting each (UAV, face)'s cheapest option first finds, per pair, the same best
    (crossing-free first, then cost, then position) as counting every option."""
    rng = np.random.default_rng(seed)
    cands = []
    options = [(h, f, pos) for h in range(4) for f in range(3) for pos in range(1, 9)]
    for k in rng.permutation(len(options))[: int(rng.integers(1, 60))].tolist():
        h, f, pos = options[k]  # one option per (UAV, face, position), as in a real zone
        cost = float(rng.choice([1.0, 2.0, rng.uniform(0, 50)]))  # ties on purpose
        cands.append((cost, h, f, pos, 100 + f))
    crossing = {(c[1], c[3], c[4]): int(rng.integers(0, 3)) for c in cands}
    calls: list[int] = []

    def crossings(opts):
        calls.append(len(opts))
        return np.array([crossing[o] for o in opts])

    lazy = _lazy_counts(cands, crossings)
    full = [crossing[(c[1], c[3], c[4])] for c in cands]

    def best(counts):
        out: dict = {}
        for c, n in zip(cands, counts, strict=True):
            if n < 0:
                continue
            key = (min(n, 1), c[0], c[3])
            if (c[1], c[2]) not in out or key < out[(c[1], c[2])]:
                out[(c[1], c[2])] = key
        return out

    assert best(lazy) == best(full)
    assert all(n == full[i] for i, n in enumerate(lazy) if n >= 0)
    assert len(calls) <= 2 and sum(calls) <= len(cands)


@pytest.mark.parametrize("seed", SEEDS)
def test_assignment_rules(seed, city_factory):
    """Every target once; each zone's targets contiguous in its son's route; the zone's
    fathers distinct, not the son, as many as asked."""
    routes, zones = _assigned(city_factory, seed)
    targets = [p for p, inf in enumerate(routes.info) if inf.kind == "target"]
    served = [p for r in routes.routes for p in r if routes.info[p].kind == "target"]
    assert sorted(served) == sorted(targets)
    for z, spec in zones.items():
        son = routes.sons[z]
        r = routes.routes[son]
        idx = [i for i, p in enumerate(r) if p in spec.targets]
        assert sorted(r[i] for i in idx) == sorted(spec.targets)
        assert idx == list(range(idx[0], idx[-1] + 1))
        uavs = [h for h, _ in routes.fathers[z]]
        assert len(set(uavs)) == len(uavs) == spec.fathers
        assert son not in uavs
        for h, slot in routes.fathers[z]:
            assert slot.point in routes.routes[h]
