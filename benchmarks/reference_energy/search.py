"""Time-expanded label search over (lattice node, arrival-time bucket) with a few speed levels.

A label is (node, arrival hour, cost S so far, parent label, speed of the leg
into the node). The table keeps the cheapest label per (node, bucket of
``bucket_hours``). Buckets are settled in time order: every label of bucket
b is expanded along every out-edge at every speed level, each leg priced by
``reference_energy.price_voyage_legs`` at the label's own hour (so moving
weather is met when the ship meets it), and the new labels go to the bucket
of their arrival (the same bucket again when a leg is shorter than a bucket:
a bucket is swept until nothing in it improves). Pruned:

* a label that cannot reach the end by the arrival even at v_max over the
  shortest lattice distance to the end (plus the fastest current);
* with ``dominance`` (default): a label no cheaper than a label of the same
  node in an earlier bucket (earlier and cheaper is better: the ship could
  have sailed slower); exact for weather that does not change with time.

At the end, the cheapest label of the end node that arrives in time. Legs
that leave the field, meet a weather limit or lose headway are never taken;
the lattice edges are coast-clear by construction (``benchmarks.reference``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from benchmarks.baselines.reference_cost import pair_lengths_and_tangents
from benchmarks.baselines.reference_energy import Voyage, _pieces, price_chains
from benchmarks.reference.search import _max_current, _terminal_edges

__all__ = ["EnergySearchResult", "TimeGraph", "build_time_graph", "energy_search"]


@dataclass
class TimeGraph:
    """The lattice with the start (id N) and the end (id N + 1) joined in:
    xy (N + 2, 2), CSR indptr / dst / length (nm) of directed edges (src:
    the source of each), and the shortest lattice distance (nm) from every
    node to the end."""

    xy: np.ndarray
    indptr: np.ndarray
    dst: np.ndarray
    length: np.ndarray
    to_end_nm: np.ndarray
    start_id: int
    end_id: int
    next_to_end: np.ndarray  # the next node of a shortest lattice path to the end (-9999: none)
    src: np.ndarray
    _pieces: tuple | None = None

    def edge_pieces(self, problem, chunk=200_000) -> tuple:
        """First points (E, Q, 2), lengths (E, Q) and tangents (E, Q, 2) of
        every edge's Q pieces, cut once (they do not depend on time or speed)."""
        if self._pieces is None:
            parts = [
                _pieces(problem, self.xy[self.src[lo : lo + chunk]], self.xy[self.dst[lo : lo + chunk]])
                for lo in range(0, self.dst.size, chunk)
            ]
            self._pieces = tuple(np.concatenate([p[i] for p in parts]) for i in range(3))
        return self._pieces

    def shortest_route(self) -> np.ndarray | None:
        """The shortest lattice route from the start to the end (by length), or None."""
        if not np.isfinite(self.to_end_nm[self.start_id]):
            return None
        chain = [self.start_id]
        while chain[-1] != self.end_id:
            chain.append(int(self.next_to_end[chain[-1]]))
        return self.xy[np.asarray(chain)].copy()


@dataclass
class EnergySearchResult:
    route: np.ndarray  # (m, 2) start, lattice nodes, end
    speeds_kn: np.ndarray  # (m - 1,) speed level of each leg
    S: float  # label cost at the end
    arrival_hours: float
    found: bool
    labels: int  # labels kept
    expanded: int  # labels expanded
    priced_legs: int
    seconds: float
    shortest_nm: float  # shortest lattice distance start -> end


def build_time_graph(problem, lattice, coast, min_leg_nm, max_leg_nm) -> TimeGraph:
    """The lattice's CSR plus the legs from the start and into the end
    (``benchmarks.reference.search._terminal_edges``) and the direct leg when
    it is short and clear; edge lengths and distances to the end."""
    n = lattice.n_nodes
    start_id, end_id = n, n + 1
    xy = np.vstack([lattice.node_xy, problem.start[None], problem.end[None]])
    src = np.repeat(np.arange(n), np.diff(lattice.indptr))
    dst = lattice.indices
    from_start = _terminal_edges(problem, lattice, coast, problem.start, min_leg_nm, max_leg_nm, towards=False)
    into_end = _terminal_edges(problem, lattice, coast, problem.end, min_leg_nm, max_leg_nm, towards=True)
    extra_src = [np.full(from_start.size, start_id), into_end]
    extra_dst = [from_start, np.full(into_end.size, end_id)]
    direct, _ = pair_lengths_and_tangents(problem.geometry, problem.start, problem.end)
    if direct <= max_leg_nm and not coast.crosses_interior(problem.start, problem.end)[0]:
        extra_src.append(np.array([start_id]))
        extra_dst.append(np.array([end_id]))
    src = np.concatenate([src, *extra_src]).astype(np.int64)
    dst = np.concatenate([dst, *extra_dst]).astype(np.int64)
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    length, _ = pair_lengths_and_tangents(problem.geometry, xy[src], xy[dst])
    indptr = np.searchsorted(src, np.arange(n + 3))
    reverse = csr_matrix((np.maximum(length, 1e-12), (dst, src)), shape=(n + 2, n + 2))
    to_end, following = dijkstra(reverse, directed=True, indices=end_id, return_predecessors=True)
    return TimeGraph(
        xy=xy,
        indptr=indptr,
        dst=dst,
        length=length,
        to_end_nm=to_end,
        start_id=start_id,
        end_id=end_id,
        next_to_end=following,
        src=src,
    )


class _Labels:
    """Append-only label store (node, hour, cost, parent, speed)."""

    def __init__(self):
        self.parts = {k: [] for k in ("node", "hour", "cost", "parent", "speed")}
        self.size = 0
        self._flat = None

    def add(self, **arrays) -> np.ndarray:
        m = int(np.asarray(arrays["node"]).size)
        for k, v in arrays.items():
            self.parts[k].append(np.broadcast_to(np.asarray(v), (m,)).copy())
        ids = np.arange(self.size, self.size + m)
        self.size += m
        self._flat = None
        return ids

    def __getitem__(self, key) -> np.ndarray:
        if self._flat is None:
            self._flat = {k: np.concatenate(v) for k, v in self.parts.items()}
            self.parts = {k: [v] for k, v in self._flat.items()}
        return self._flat[key]


def _expand(
    problem,
    voyage: Voyage,
    graph: TimeGraph,
    labels: _Labels,
    ids,
    levels,
    deadline,
    current,
    floor,
    nonnegative,
    chunk,
):
    """Price every (label, out-edge, speed level) of the labels ``ids``;
    returns the candidate labels (dst, hour, cost, parent, speed) that can
    still arrive in time and beat the floor of their node, and the number of
    legs priced. ``current``: the fastest current (kn); ``nonnegative``: no
    leg can cost less than nothing (then a label already at its
    neighbour's floor is not priced)."""
    reach = float(levels.max()) + current
    node, hour, cost = labels["node"][ids], labels["hour"][ids], labels["cost"][ids]
    counts = graph.indptr[node + 1] - graph.indptr[node]
    owner = np.repeat(np.arange(ids.size), counts)
    edge = np.repeat(graph.indptr[node], counts) + (
        np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    )
    dst = graph.dst[edge]
    slack = deadline - hour[owner] - graph.to_end_nm[dst] / reach
    keep = graph.length[edge] / reach <= slack
    if nonnegative:
        keep &= cost[owner] < floor[dst]
    owner, edge, dst = owner[keep], edge[keep], dst[keep]
    k = levels.size
    owner, edge, dst = np.repeat(owner, k), np.repeat(edge, k), np.repeat(dst, k)
    speed = np.tile(levels, keep.sum())
    fits = graph.length[edge] / (speed + current) <= deadline - hour[owner] - graph.to_end_nm[dst] / reach
    owner, edge, dst, speed = owner[fits], edge[fits], dst[fits], speed[fits]
    found = {k: [] for k in ("node", "hour", "cost", "parent", "speed")}
    for lo in range(0, owner.size, chunk):
        sl = slice(lo, lo + chunk)
        legs = _price_edges(problem, voyage, graph, edge[sl], speed[sl], hour[owner[sl]])
        arrive = legs["arrival"]
        new_cost = cost[owner[sl]] + legs["cost"]
        good = legs["ok"] & (arrive + graph.to_end_nm[dst[sl]] / reach <= deadline) & (new_cost < floor[dst[sl]])
        for key, val in (
            ("node", dst[sl]),
            ("hour", arrive),
            ("cost", new_cost),
            ("parent", ids[owner[sl]]),
            ("speed", speed[sl]),
        ):
            found[key].append(val[good])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in found.items()}, int(owner.size)


def _price_edges(problem, voyage: Voyage, graph: TimeGraph, edges, speeds, hours) -> dict:
    """Cost (w_T time + w_C comfort + w_E energy), arrival and ok of the
    edges ``edges`` sailed at ``speeds`` (kn) from ``hours`` (h): the legs of
    ``price_voyage_legs``, with the pieces cut once per edge."""
    first, lengths, tangents = (arr[edges] for arr in graph.edge_pieces(problem))
    q = lengths.shape[1]
    price = price_chains(problem, voyage, first, lengths, tangents, np.repeat(speeds[:, None], q, axis=1), hours)
    w_T, w_C, w_E = voyage.resolved_weights(problem)
    cost = w_T * price["time"].sum(axis=1) + w_C * price["comfort"].sum(axis=1)
    if w_E != 0.0:
        cost = cost + w_E * price["energy"].sum(axis=1)
    return {"cost": cost, "arrival": price["arrival"][:, -1], "ok": price["ok"].all(axis=1)}


def _insert(labels: _Labels, best_cost, best_id, cand, bucket_hours, n_buckets) -> int:
    """Keep, per (node, bucket), the cheapest candidate if it beats the table; returns how many were kept."""
    if cand["node"].size == 0:
        return 0
    node = cand["node"].astype(np.int64)
    bucket = np.minimum((cand["hour"] / bucket_hours).astype(np.int64), n_buckets - 1)
    key = node * n_buckets + bucket
    order = np.lexsort((cand["cost"], key))
    first = order[np.r_[True, key[order][1:] != key[order][:-1]]]
    better = cand["cost"][first] < best_cost[node[first], bucket[first]]
    first = first[better]
    if first.size == 0:
        return 0
    ids = labels.add(**{k: v[first] for k, v in cand.items()})
    best_cost[node[first], bucket[first]] = cand["cost"][first]
    best_id[node[first], bucket[first]] = ids
    return int(first.size)


def _trace(labels: _Labels, graph: TimeGraph, last: int):
    chain, speeds = [], []
    while last >= 0:
        chain.append(int(labels["node"][last]))
        speeds.append(float(labels["speed"][last]))
        last = int(labels["parent"][last])
    chain, speeds = chain[::-1], speeds[::-1][1:]
    return graph.xy[np.asarray(chain)].copy(), np.asarray(speeds)


class _Table:
    """The search's state: the cheapest label per (node, bucket), the labels,
    which were expanded, and each node's floor (its cheapest cost in a
    settled bucket)."""

    def __init__(self, graph: TimeGraph, n_buckets: int):
        n_nodes = graph.xy.shape[0]
        self.best_cost = np.full((n_nodes, n_buckets), np.inf)
        self.best_id = np.full((n_nodes, n_buckets), -1, dtype=np.int64)
        self.labels = _Labels()
        start = self.labels.add(node=graph.start_id, hour=0.0, cost=0.0, parent=-1, speed=np.nan)
        self.best_cost[graph.start_id, 0], self.best_id[graph.start_id, 0] = 0.0, start[0]
        self.expanded = np.zeros(1, dtype=bool)
        self.floor = np.full(n_nodes, np.inf)
        self.counts = {"expanded": 0, "priced": 0}

    def frontier(self, b: int, end_id: int, dominance: bool) -> np.ndarray:
        """Labels of bucket b still to expand (not the end's; with dominance, below their node's floor)."""
        if self.expanded.size < self.labels.size:
            grown = np.zeros(self.labels.size - self.expanded.size, dtype=bool)
            self.expanded = np.concatenate([self.expanded, grown])
        ids = self.best_id[:, b]
        ids = ids[ids >= 0]
        ids = ids[~self.expanded[ids]]
        ids = ids[self.labels["node"][ids] != end_id]
        if dominance:
            ids = ids[self.labels["cost"][ids] < self.floor[self.labels["node"][ids]]]
        return ids


def _failed(problem, table: _Table, t0, shortest) -> EnergySearchResult:
    return EnergySearchResult(
        np.vstack([problem.start, problem.end]),
        np.zeros(1),
        math.inf,
        math.nan,
        False,
        table.labels.size,
        table.counts["expanded"],
        table.counts["priced"],
        time.perf_counter() - t0,
        shortest,
    )


def _found(problem, graph: TimeGraph, table: _Table, last: int, t0, shortest) -> EnergySearchResult:
    route, speeds = _trace(table.labels, graph, last)
    route[0], route[-1] = problem.start, problem.end
    return EnergySearchResult(
        route,
        speeds,
        float(table.labels["cost"][last]),
        float(table.labels["hour"][last]),
        True,
        table.labels.size,
        table.counts["expanded"],
        table.counts["priced"],
        time.perf_counter() - t0,
        shortest,
    )


def energy_search(
    problem,
    voyage: Voyage,
    graph: TimeGraph,
    levels=(8.0, 10.0, 12.0, 14.0, 16.0),
    arrival_hours=None,
    bucket_hours=0.5,
    dominance=True,
    chunk=100_000,
    log=None,
) -> EnergySearchResult:
    """Cheapest (route, leg speeds) over the time-expanded lattice that
    arrives by ``arrival_hours`` (default voyage.arrival_hours; required)."""
    t0 = time.perf_counter()
    deadline = voyage.arrival_hours if arrival_hours is None else float(arrival_hours)
    if deadline is None:
        raise ValueError("the time-expanded search needs an arrival")
    levels = np.asarray(sorted(levels), dtype=np.float64)
    current = _max_current(problem)
    w_T, w_C, w_E = voyage.resolved_weights(problem)
    nonnegative = w_T >= 0 and w_E >= 0 and (w_C == 0 or (w_C > 0 and problem.model == "beam"))
    n_buckets = int(math.floor(deadline / bucket_hours)) + 1
    table = _Table(graph, n_buckets)
    no_floor = np.full(graph.xy.shape[0], np.inf)
    shortest = float(graph.to_end_nm[graph.start_id])
    if not math.isfinite(shortest) or shortest / (levels.max() + current) > deadline:
        return _failed(problem, table, t0, shortest)
    for b in range(n_buckets):
        # a leg shorter than a bucket lands in the same bucket: sweep it until nothing in it improves
        while (ids := table.frontier(b, graph.end_id, dominance)).size:
            table.expanded[ids] = True
            table.counts["expanded"] += ids.size
            floor = table.floor if dominance else no_floor
            cand, priced = _expand(
                problem, voyage, graph, table.labels, ids, levels, deadline, current, floor, nonnegative, chunk
            )
            table.counts["priced"] += priced
            _insert(table.labels, table.best_cost, table.best_id, cand, bucket_hours, n_buckets)
        if dominance:
            table.floor = np.minimum(table.floor, table.best_cost[:, b])
        if log is not None and b % 10 == 0:
            log(
                f"bucket {b}/{n_buckets}: {table.labels.size} labels, {table.counts['priced']} legs priced, "
                f"{time.perf_counter() - t0:.1f} s"
            )
    end_costs = table.best_cost[graph.end_id]
    if not np.isfinite(end_costs).any():
        return _failed(problem, table, t0, shortest)
    last = int(table.best_id[graph.end_id, int(np.argmin(end_costs))])
    return _found(problem, graph, table, last, t0, shortest)
