"""Corridors for the annealer: a coarse, cost-aware, time-dependent lattice search over open water.

On a real coastline the paper's ``2^n`` island-bypass families are
astronomically many, and none may enter the corridor the optimum takes. So
the solver first searches a lattice of open-water nodes (spacing about a
third of the waypoint spacing ``L_d``; edges along every lattice direction
up to ``2 L_d`` long, each checked against the grown coast) with the route
cost itself, priced at the time the ship gets there
(``kernel.lattice_search``). Re-running the search with the edges near the
corridors already found made dearer gives a few *diverse* corridors, which
enter the annealing batch beside the bypass families (docs/algorithm.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..kernel.earth import NM_PER_DEGREE
from ..kernel.land import LandRaster, clearance
from .exact import obstacle_index
from .raster import BAND_CELLS

PROBE_SPACING_NM = 0.5
MAX_NODES = 60_000
MAX_EDGE_CELLS = 8.5  # edges reach at most this many lattice steps


class Lattice(NamedTuple):
    """Open-water nodes and their feasible edges (host arrays)."""

    points: np.ndarray  # (N, 2) route coordinates
    neighbours: np.ndarray  # (N, E) int32 head node of each edge, -1 for none
    cell_nm: float


def _offsets(
    reach_x: float, reach_y: float, cell_x_nm: float, cell_y_nm: float, min_leg_nm: float, max_leg_nm: float
) -> np.ndarray:
    """One lattice step per heading: the shortest multiple of each direction at least ``min_leg_nm`` long.

    Directions are the steps ``(di, dj)`` in lowest terms within ``max_leg_nm``.
    With ``min_leg_nm`` the waypoint rule's ``L_d / 2``, every lattice path
    keeps the rule, so the search ranks routes that can be reported.
    """
    steps = []
    for di in range(-int(reach_x), int(reach_x) + 1):
        for dj in range(-int(reach_y), int(reach_y) + 1):
            length = math.hypot(di * cell_x_nm, dj * cell_y_nm)
            if (di, dj) == (0, 0) or math.gcd(abs(di), abs(dj)) != 1 or length > max_leg_nm:
                continue
            multiple = max(1, math.ceil(min_leg_nm / length - 1e-9))
            if multiple * length <= max_leg_nm:
                steps.append((multiple * di, multiple * dj))
    return np.array(steps, dtype=np.int64)


CHUNK = 32768


@jax.jit
def _edge_reach(tails, heads, land: LandRaster, fractions):
    """Provable clearance (nm) at probes spread evenly along each edge."""
    probes = tails[:, None, :] + fractions[None, :, None] * (heads - tails)[:, None, :]
    return clearance(land, probes)


def _length_bound(a, b, sphere: bool) -> np.ndarray:
    """NumPy twin of ``kernel.land.coordinate_length_bound`` (host side, no compile)."""
    step = b - a
    if not sphere:
        return np.hypot(step[:, 0], step[:, 1])
    nearest = np.where(a[:, 1] * b[:, 1] <= 0, 0.0, np.minimum(np.abs(a[:, 1]), np.abs(b[:, 1])))
    return NM_PER_DEGREE * np.hypot(step[:, 0] * np.cos(np.radians(nearest)), step[:, 1])


def _classify_edges(tails, heads, land: LandRaster, sphere: bool, deep_nm: float, max_leg_nm: float):
    """Per edge: provably clear (by the raster), or surely blocked (a probe deep in land); else neither.

    Edges are processed in chunks of one compiled shape (padded).
    """
    probes = int(min(256, max(2, math.ceil(1.2 * max_leg_nm / PROBE_SPACING_NM) + 1)))
    fractions = jnp.linspace(0.0, 1.0, probes)
    length = _length_bound(tails.astype(np.float64), heads.astype(np.float64), sphere)
    clear = np.zeros(tails.shape[0], bool)
    blocked = np.zeros(tails.shape[0], bool)
    deepest = np.zeros(tails.shape[0])  # fraction along the edge of its probe nearest to (or deepest in) land
    for start in range(0, tails.shape[0], CHUNK):
        stop = min(start + CHUNK, tails.shape[0])
        pad = CHUNK - (stop - start)
        a = np.concatenate([tails[start:stop], np.repeat(tails[:1], pad, axis=0)])
        b = np.concatenate([heads[start:stop], np.repeat(tails[:1], pad, axis=0)])
        reach = np.asarray(_edge_reach(jnp.asarray(a), jnp.asarray(b), land, fractions))[: stop - start]
        piece = length[start:stop, None] / (probes - 1)
        clear[start:stop] = np.all(reach[:, :-1] + reach[:, 1:] > piece, axis=1)
        blocked[start:stop] = np.min(reach, axis=1) + float(land.error_nm) < -deep_nm
        deepest[start:stop] = np.asarray(fractions)[np.argmin(reach, axis=1)]
    return clear, blocked & ~clear, deepest


def _node_reach(nodes, land: LandRaster) -> np.ndarray:
    """Provable clearance at the nodes, through the padded edge program (one compile)."""
    reach = np.empty(nodes.shape[0])
    fractions = jnp.zeros((2,))
    for start in range(0, nodes.shape[0], CHUNK):
        chunk = nodes[start : start + CHUNK].astype(np.float32)
        pad = np.repeat(chunk[:1], CHUNK - chunk.shape[0], axis=0)
        a = jnp.asarray(np.concatenate([chunk, pad]))
        reach[start : start + chunk.shape[0]] = np.asarray(_edge_reach(a, a, land, fractions))[: chunk.shape[0], 0]
    return reach


def _grid(land: LandRaster, geometry: str, cell_nm: float):
    x0, x1 = float(land.x[0]), float(land.x[-1])
    y0, y1 = float(land.y[0]), float(land.y[-1])
    if geometry == "sphere":
        dy = cell_nm / NM_PER_DEGREE
        dx = cell_nm / (NM_PER_DEGREE * math.cos(math.radians(0.5 * (y0 + y1))))
    else:
        dx = dy = cell_nm
    return np.arange(x0 + 0.5 * dx, x1, dx), np.arange(y0 + 0.5 * dy, y1, dy), dx, dy


def build_lattice(
    problem, land: LandRaster, max_leg_nm: float, cell_nm: float | None = None, min_leg_nm: float = 0.0
) -> Lattice:
    """The open-water lattice of ``problem`` over its land raster's extent.

    Nodes lie in open water (provably, or by an exact test); an edge is kept
    when it is at most ``max_leg_nm`` long and clear of the grown obstacles,
    proved by the raster or, where the raster cannot tell, by the exact test.
    """
    sphere = problem.geometry == "sphere"
    land_host = LandRaster(*(np.asarray(a) for a in land))
    cell_nm = _lattice_cell(problem, land_host, cell_nm)
    x, y, dx, dy = _grid(land_host, problem.geometry, cell_nm)
    gx, gy = np.meshgrid(x, y)
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    land_jax = LandRaster(*(jnp.asarray(a, jnp.float32) for a in land_host))
    index = obstacle_index(problem.obstacles)
    reach = _node_reach(nodes, land_jax)
    water = _water_nodes(nodes, reach, float(land_host.error_nm), index)
    grid_id = np.full(gx.size, -1, np.int64)
    grid_id[water] = np.arange(int(water.sum()))
    grid_id = grid_id.reshape(gx.shape)
    cell_x_nm = dx * (NM_PER_DEGREE * math.cos(math.radians(float(np.max(np.abs(y)))))) if sphere else dx
    cell_y_nm = dy * (NM_PER_DEGREE if sphere else 1.0)
    max_leg_nm = min(max_leg_nm, MAX_EDGE_CELLS * cell_nm)
    min_leg_nm = min(min_leg_nm, 0.5 * max_leg_nm)
    offsets = _offsets(max_leg_nm / cell_x_nm, max_leg_nm / cell_y_nm, cell_x_nm, cell_y_nm, min_leg_nm, max_leg_nm)
    rows, cols = np.nonzero(grid_id >= 0)
    tails_id = grid_id[rows, cols]
    tail_rows, edge_slots, head_ids = _candidate_edges(rows, cols, grid_id, offsets)
    water_nodes = nodes[water]
    tails, heads = water_nodes[tails_id[tail_rows]], water_nodes[head_ids]
    short = np.asarray(problem.geometry_object.distance_np(tails, heads)) <= max_leg_nm
    tail_rows, edge_slots, head_ids, tails, heads = (v[short] for v in (tail_rows, edge_slots, head_ids, tails, heads))
    node_reach = reach[water][tails_id]
    clear = _clear_edges(
        tails, heads, node_reach[tail_rows] + node_reach[head_ids], land_host, land_jax, index, sphere, max_leg_nm
    )
    neighbours = np.full((tails_id.size, offsets.shape[0]), -1, np.int32)
    neighbours[tail_rows[clear], edge_slots[clear]] = head_ids[clear]
    return Lattice(points=water_nodes, neighbours=neighbours, cell_nm=cell_nm)


def _lattice_cell(problem, land_host: LandRaster, cell_nm: float | None) -> float:
    """The lattice's cell in nm: as asked (default a quarter of the spacing), at least enough to stay under MAX_NODES."""
    cell_nm = cell_nm or max(problem.spacing / 4.0, 1e-6)
    span = np.array([land_host.x[-1] - land_host.x[0], land_host.y[-1] - land_host.y[0]])
    if problem.geometry == "sphere":
        span = span * np.array([NM_PER_DEGREE * math.cos(math.radians(float(np.mean(land_host.y)))), NM_PER_DEGREE])
    return max(cell_nm, float(np.sqrt(span[0] * span[1] / MAX_NODES)))


def _water_nodes(nodes, reach, error_nm: float, index) -> np.ndarray:
    """``(N,)`` True for nodes in open water: provably by the raster, or by the exact test where it cannot tell."""
    water = reach > 0
    unsure = ~water & (reach > -3.0 * error_nm - 1.0)
    if unsure.any():
        import shapely

        inside = np.zeros(unsure.sum(), bool)
        hits, _ = index.tree.query(shapely.points(nodes[unsure]), predicate="within")
        inside[hits] = True
        water[np.flatnonzero(unsure)[~inside]] = True
    return water


def _candidate_edges(rows, cols, grid_id, offsets):
    """Every (tail row, edge slot, head id) of water nodes joined by one of ``offsets`` (before any test)."""
    tail_rows, edge_slots, head_ids = [], [], []
    ny, nx = grid_id.shape
    for e, (di, dj) in enumerate(offsets):
        r, c = rows + dj, cols + di
        ok = (r >= 0) & (r < ny) & (c >= 0) & (c < nx)
        head_id = np.full(rows.size, -1, np.int64)
        head_id[ok] = grid_id[r[ok], c[ok]]
        have = np.flatnonzero(head_id >= 0)
        tail_rows.append(have)
        edge_slots.append(np.full(have.size, e))
        head_ids.append(head_id[have])
    return tuple(np.concatenate(v) for v in (tail_rows, edge_slots, head_ids))


def _clear_edges(tails, heads, end_reach, land_host: LandRaster, land_jax: LandRaster, index, sphere: bool, max_leg_nm):
    """``(E,)`` True for edges clear of the grown obstacles: by the raster where it can prove it, else exactly."""
    # Raster values below minus (band width + error) lie provably on land (geography.raster).
    unit = NM_PER_DEGREE if sphere else 1.0
    raster_cell = float(max(np.diff(land_host.x[:2])[0] * unit, np.diff(land_host.y[:2])[0] * unit))
    deep_nm = (BAND_CELLS + 1) * raster_cell
    # Two balls of provable clearance round the ends that meet cover the edge: clear without probes.
    ends = end_reach > _length_bound(tails, heads, sphere)
    clear = ends.copy()
    blocked = np.zeros(ends.size, bool)
    deepest = np.zeros(ends.size)
    probe = np.flatnonzero(~ends)
    c, b, d = _classify_edges(
        tails[probe].astype(np.float32), heads[probe].astype(np.float32), land_jax, sphere, deep_nm, max_leg_nm
    )
    clear[probe], blocked[probe], deepest[probe] = c, b, d
    doubt = np.flatnonzero(~clear & ~blocked)
    if doubt.size:
        # A probe strictly inside an obstacle blocks its edge: one fast point test settles most doubts.
        inside = index.points_inside(tails[doubt] + deepest[doubt, None] * (heads[doubt] - tails[doubt]))
        doubt = doubt[~inside]
    if doubt.size:
        clear[doubt] = ~index.legs_blocked(tails[doubt], heads[doubt])
    return clear


def connect(lattice: Lattice, point, problem, max_leg_nm: float, tries: int = 64) -> int:
    """The nearest lattice node joined to ``point`` by a leg clear of obstacles (-1 if none)."""
    if lattice.points.shape[0] == 0:
        return -1
    geometry = problem.geometry_object
    distance = np.asarray(geometry.distance_np(np.broadcast_to(point, lattice.points.shape), lattice.points))
    order = np.argsort(distance)[:tries]
    order = order[distance[order] <= max_leg_nm]
    if not order.size:
        return -1
    index = obstacle_index(problem.obstacles)
    free = ~index.legs_blocked(np.broadcast_to(point, (order.size, 2)), lattice.points[order])
    return int(order[np.argmax(free)]) if free.any() else -1


def path_to(labels_parent: np.ndarray, target: int) -> list[int]:
    """Node indices from the source to ``target`` along the search tree (empty if unreachable)."""
    path, node, guard = [], int(target), labels_parent.size + 1
    while node >= 0 and guard > 0:
        path.append(node)
        node = int(labels_parent[node])
        guard -= 1
    return path[::-1]
