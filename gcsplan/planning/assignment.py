"""Navigation-aware target assignment by sequential insertion (paper Sections 4, 4.1, 4.2).

At each step k (Figure 4):

- if the last target placed lies in a zone whose other targets are not all
  placed yet, the next of them goes to that zone's son, next to its block of
  zone targets (so that the son enters and leaves the zone once);
- if it completed a zone, the zone's fathers are chosen (:mod:`.fathers`);
- otherwise the *farthest* target by eq. 1 (mean edge-cost distance to the
  placed waypoints plus mean distance to the placed edges) is inserted:
  before or after the endpoints of the three edges closest to it, dropping
  insertions whose new legs cross another UAV's path, the best insertion per UAV
  being the one with the smallest path increase, and the UAV by eq. 2 with the
  quadratic alpha(k) of :func:`alpha_schedule`.

When every candidate crosses another path, the search widens to every position
of every route, and only then accepts the fewest crossings.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .fathers import FaceCandidate, choose_fathers
from .routes import FatherSlot, Routes, _point_polyline_distances

__all__ = ["ZoneSpec", "alpha_schedule", "assign", "eq2_cost"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ZoneSpec:
    """What assignment needs of a zone with targets.

    ``targets`` are table indices; ``faces`` the open faces with, per face and
    father count, the table indices of their points (``face_points``).
    """

    id: str
    targets: tuple[int, ...]
    fathers: int
    faces: tuple[FaceCandidate, ...]
    face_points: tuple[tuple[tuple[int, ...], ...], ...]


def alpha_schedule(k: int, n: int, alpha_min: float, alpha_max: float) -> float:
    """alpha(k) of eq. 2: quadratic in the step, alpha_min at k = 1 and k = n.

    The peak alpha_max is at k = (n + 1) / 2, the middle step (the paper's
    "k = n/2", read symmetrically so that both ends get alpha_min).
    """
    if n <= 2:
        return float(alpha_min)
    c = (n + 1) / 2.0
    x = (k - c) / (c - 1.0)
    return float(alpha_min + (alpha_max - alpha_min) * max(0.0, 1.0 - x * x))


def eq2_cost(lengths: FloatArray, g: int, increase: float, alpha: float) -> float:
    """f_p of eq. 2 for adding ``increase`` metres to UAV ``g``'s path."""
    new = lengths.copy()
    new[g] += increase
    spread = float(np.std(new, ddof=1)) if new.shape[0] > 1 else 0.0
    mean = max(float(np.mean(new)), 1e-9)
    return (spread / alpha + alpha * increase) / mean


@dataclass
class _Candidate:
    uav: int
    pos: int
    increase: float
    crossings: int


def _insertion_increase(routes: Routes, route: Sequence[int], pos: int, p: int) -> float:
    d = routes.table.lengths
    a, b = route[pos - 1], route[pos]
    return float(d[a, p] + d[p, b] - d[a, b])


def _best_per_uav(
    routes: Routes, p: int, positions: Mapping[int, Sequence[int]]
) -> list[_Candidate]:
    """Cheapest non-crossing insertion of ``p`` per UAV among ``positions``; if a UAV has
    none that is crossing-free, its entry carries the fewest crossings instead (ties: the
    smaller increase, then the earlier position).

    Crossings are counted for each UAV's cheapest insertion first; only UAVs whose cheapest
    one crosses have their other insertions counted (the result is the same as counting all).
    """
    groups: dict[int, list[tuple[float, int]]] = {}
    unordered: set[int] = set()  # a NaN increase: count every insertion, in position order
    for h, poss in positions.items():
        route = routes.routes[h]
        opts = [(_insertion_increase(routes, route, k, p), k) for k in sorted(set(poss))]
        if any(inc != inc for inc, _ in opts):
            unordered.add(h)
        elif opts:
            opts.sort()
        if opts:
            groups[h] = opts
    if not groups:
        return []

    def counts(opts: list[tuple[int, int]]) -> list[int]:
        legs = [(h, [(routes.routes[h][k - 1], p), (p, routes.routes[h][k])]) for h, k in opts]
        return [int(n) for n in routes.crossing_counts(legs).tolist()]

    best: dict[int, _Candidate] = {}
    rest: list[tuple[int, float, int]] = []
    firsts = counts([(h, opts[0][1]) for h, opts in groups.items()])
    for (h, opts), n in zip(groups.items(), firsts, strict=True):
        inc, k = opts[0]
        best[h] = _Candidate(h, k, inc, n)
        if n or h in unordered:
            rest.extend((h, inc2, k2) for inc2, k2 in opts[1:])
    if rest:
        for (h, inc, k), n in zip(rest, counts([(h, k) for h, _, k in rest]), strict=True):
            c = best[h]
            if (n, inc, k) < (c.crossings, c.increase, c.pos):
                best[h] = _Candidate(h, k, inc, n)
    return [best[h] for h in positions if h in best]


def _edges(routes: Routes) -> list[tuple[int, int]]:
    seen: dict[tuple[int, int], None] = {}
    for r in routes.routes:
        for a, b in itertools.pairwise(r):
            seen[(a, b) if a <= b else (b, a)] = None
    return list(seen)


def _farthest(routes: Routes, pool: Sequence[int], everyone: Sequence[int]
              ) -> tuple[int, FloatArray, list[tuple[int, int]]]:
    """Eq. 1: the target of ``pool`` farthest from the placed waypoints and edges.

    ``everyone`` is the fixed list of all targets (distances to edges are cached for it).
    """
    d = routes.table.lengths
    assigned = routes.assigned_points()
    cand = np.asarray(pool)
    # row means as np.mean computes them (the row sums over the count)
    term = np.add.reduce(d[cand[:, None], np.asarray(assigned, dtype=np.intp)], axis=1) \
        / len(assigned)
    edges = _edges(routes)
    rows = np.searchsorted(np.asarray(everyone), cand)
    dist = routes.target_edge_distances(everyone, edges)[rows]
    if dist.shape[1]:
        term = term + np.add.reduce(dist, axis=1) / dist.shape[1]
    k = int(np.argmax(term))
    return int(cand[k]), dist[k], edges


def _choose_uav(
    routes: Routes, cands: list[_Candidate], alpha: float
) -> _Candidate | None:
    clean = [c for c in cands if c.crossings == 0]
    pool = clean or (
        [c for c in cands if c.crossings == min(x.crossings for x in cands)] if cands else []
    )
    if not pool:
        return None
    return pool[int(np.argmin(_eq2_costs(routes.lengths, pool, alpha)))]


def _eq2_costs(lengths: FloatArray, pool: Sequence[_Candidate], alpha: float) -> FloatArray:
    """:func:`eq2_cost` of every candidate at once (one row of path lengths per candidate).

    The spread and mean are written out as ``np.std(ddof=1)`` and ``np.mean`` compute them
    (row sums, the mean, squared deviations, their sum over ``m - 1``), without the
    wrappers' per-call work."""
    k, m = len(pool), lengths.shape[0]
    inc = np.array([c.increase for c in pool])
    new = np.empty((k, m))
    new[:] = lengths
    new[np.arange(k), [c.uav for c in pool]] += inc
    total = np.add.reduce(new, axis=1)
    if m > 1:
        dev = new - (total / m)[:, None]
        np.square(dev, out=dev)
        spread = np.sqrt(np.add.reduce(dev, axis=1) / (m - 1))
    else:
        spread = np.zeros(k)
    mean = np.maximum(total / m, 1e-9)
    return np.asarray((spread / alpha + alpha * inc) / mean)


def _insert_free_target(routes: Routes, p: int, edge_dist: FloatArray,
                        edges: list[tuple[int, int]], alpha: float,
                        forbidden: set[int]) -> int:
    """Section 4.1 (b)-(c) for target ``p``; returns the chosen UAV."""
    order: list[int] = np.argsort(edge_dist, kind="stable")[:3].tolist() if edges else []
    ends = {0} if not edges else {w for k in order for w in edges[int(k)]}
    positions: dict[int, list[int]] = {}
    for h, r in enumerate(routes.routes):
        if h in forbidden:
            continue
        gaps = set(routes.open_gaps(r))
        poss = [k for i, w in enumerate(r) if w in ends for k in (i, i + 1) if k in gaps]
        if poss:
            positions[h] = poss
    cands = _best_per_uav(routes, p, positions)
    if not any(c.crossings == 0 for c in cands):
        every = {h: routes.open_gaps(r) for h, r in enumerate(routes.routes) if h not in forbidden}
        cands = _best_per_uav(routes, p, every)
    choice = _choose_uav(routes, cands, alpha)
    if choice is None:  # pragma: no cover - every route has at least one gap
        raise PlanningError(f"target {routes.info[p].label}: no UAV can take it")
    routes.insert(choice.uav, choice.pos, p)
    return choice.uav


def _insert_in_block(routes: Routes, son: int, zone: str, p: int) -> None:
    """Insert a zone target next to (or inside) the son's block of that zone."""
    r = routes.routes[son]
    idx = [i for i, w in enumerate(r) if routes.block_zone(w) == zone]
    poss = list(range(idx[0], idx[-1] + 2))
    cands = _best_per_uav(routes, p, {son: poss})
    c = cands[0]
    routes.insert(son, c.pos, p)


def _place_fathers(routes: Routes, spec: ZoneSpec, son: int) -> None:
    """Section 4.2: choose the zone's fathers and insert their points."""
    if not spec.faces:
        raise PlanningError(
            f"zone {spec.id}: no open face for a father point (every side is against an "
            f"obstacle or another zone, and the top is covered)"
        )
    table = routes.table
    block = [w for w in routes.routes[son] if routes.block_zone(w) == spec.id]
    dv = float(sum(table.lengths[a, b] for a, b in itertools.pairwise(block)))

    def acyclic(h: int, pos: int) -> bool:
        return _acyclic_zone(routes, h, pos, spec.id)

    def crossings(opts: list[tuple[int, int, int]]) -> object:
        legs = []
        for h, pos, point in opts:
            r = routes.routes[h]
            legs.append((h, [(r[pos - 1], point), (point, r[pos])]))
        return routes.crossing_counts(legs)

    gaps = [routes.open_gaps(r) for r in routes.routes]
    crowded = _crowded_faces(routes, spec, son)
    choices = choose_fathers(
        routes.routes, table.points, gaps, son, spec.fathers, spec.faces,
        spec.face_points, dv, acyclic, crossings, crowded,
    )
    if len(choices) < spec.fathers:
        raise PlanningError(
            f"zone {spec.id}: needs {spec.fathers} father(s) besides its son (UAV {son + 1}) "
            f"but only {len(choices)} UAV(s) of the fleet of {routes.m} can serve it"
        )
    # fathers sharing a face may take its spaced points in any order: keep the order
    # whose insertions cross the fewest paths, then add the least length
    groups: dict[str, list[int]] = {}
    for k, ch in enumerate(choices):
        groups.setdefault(ch.face.face, []).append(k)
    orders: list[list[tuple[int, int]]] = [[]]
    for ks in groups.values():
        pts = [choices[k].point for k in ks]
        orders = [o + list(zip(ks, perm, strict=True)) for o in orders
                  for perm in itertools.permutations(pts)][:720]
    best: tuple[tuple[int, float], Routes, list[tuple[int, FatherSlot]]] | None = None
    for order in orders:
        trial = routes.copy()
        crosses, added = 0, 0.0
        slots: list[tuple[int, FatherSlot]] = []
        for k, p in sorted(order):
            ch = choices[k]
            h = ch.uav
            r = trial.routes[h]
            poss = [g for g in trial.open_gaps(r) if _acyclic_zone(trial, h, g, spec.id)]
            cands = _best_per_uav(trial, p, {h: poss})
            c = cands[0] if cands else _Candidate(h, ch.position, 0.0, 0)
            trial.insert(h, c.pos, p)
            crosses += c.crossings
            added += c.increase
            slots.append((h, FatherSlot(p, ch.face.face, ch.face.mode)))
        key = (crosses, added)
        if best is None or key < best[0]:
            best = (key, trial, slots)
    assert best is not None
    _, trial, slots = best
    for h in range(routes.m):
        if trial.routes[h] != routes.routes[h]:
            routes.set_route(h, trial.routes[h])
    routes.fathers[spec.id] = slots


def _crowded_faces(routes: Routes, spec: ZoneSpec, son: int) -> list[bool]:
    """Faces whose father points lie within two safety margins of the son's path into and
    out of the zone (the legs from the waypoint before its block to the one after)."""
    r = routes.routes[son]
    idx = [i for i, w in enumerate(r) if routes.block_zone(w) == spec.id]
    poly = routes.path_of(r[idx[0] - 1 : idx[-1] + 2])
    limit = 2.0 * routes.vertical
    if poly.shape[0] <= 1 or not spec.face_points:
        return [bool(1e9 < limit)] * len(spec.face_points)
    # every face's points in one distance call, then the nearest per face
    faces = [list(groups[-1]) for groups in spec.face_points]
    d = _point_polyline_distances(routes.table.points[[p for g in faces for p in g]], [poly])[:, 0]
    ends = np.cumsum([len(g) for g in faces]).tolist()
    return [bool(d[e - len(g) : e].min() < limit) for g, e in zip(faces, ends, strict=True)]


def _acyclic_zone(routes: Routes, h: int, pos: int, zone: str) -> bool:
    """Whether a father event of ``zone`` inserted at ``pos`` in route ``h`` keeps order."""
    seqs = []
    for g, r in enumerate(routes.routes):
        if g == h:
            seqs.append((*routes.zone_event_tuple(r[:pos]), zone,
                         *routes.zone_event_tuple(r[pos:])))
        else:
            seqs.append(routes.zone_event_tuple(r))
    return routes.order_acyclic(tuple(seqs))


def assign(
    routes: Routes,
    targets: Sequence[int],
    zones: Mapping[str, ZoneSpec],
    alpha_min: float,
    alpha_max: float,
) -> list[str]:
    """Run the insertion assignment on ``routes`` (modified in place).

    Returns the order in which targets were placed (their labels), for reports.
    """
    pending = list(targets)
    everyone = sorted(pending)
    n = len(pending)
    zone_pending = {z: set(spec.targets) for z, spec in zones.items()}
    order: list[str] = []
    k = 0
    while pending:
        k += 1
        alpha = alpha_schedule(k, n, alpha_min, alpha_max)
        p, dist, edges = _farthest(routes, pending, everyone)
        zone = routes.info[p].zone
        spec = zones.get(zone) if zone is not None else None
        # a son must leave enough other UAVs to be its fathers: any UAV may be son
        uav = _insert_free_target(routes, p, dist, edges, alpha, forbidden=set())
        pending.remove(p)
        order.append(routes.info[p].label or str(p))
        if spec is None:
            continue
        routes.sons[spec.id] = uav
        zone_pending[spec.id].discard(p)
        while zone_pending[spec.id]:
            k += 1
            rest = sorted(zone_pending[spec.id])
            q, _, _ = _farthest(routes, rest, everyone)
            _insert_in_block(routes, uav, spec.id, q)
            zone_pending[spec.id].discard(q)
            pending.remove(q)
            order.append(routes.info[q].label or str(q))
        _place_fathers(routes, spec, uav)
    return order
