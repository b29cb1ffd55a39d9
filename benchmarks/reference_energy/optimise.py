"""The energy reference end to end: scenario -> lattice -> time-expanded search -> polish -> checked voyage.

Every price comes from ``benchmarks.baselines.reference_energy``; the
lattice and the coast tests are ``benchmarks.reference``'s; results are
cached under ``benchmarks/.cache``, keyed by the scenario's bytes, the
bytes of the code that computes them, the options and a digest of the
input arrays.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
import time

import numpy as np
import shapely

from benchmarks.baselines.reference_cost import NM_PER_DEG
from benchmarks.baselines.reference_energy import voyage_cost
from benchmarks.reference.coast import CoastIndex
from benchmarks.reference.lattice import CACHE_DIR, build_lattice
from benchmarks.reference.polish import waypoint_rule_violations
from benchmarks.reference_energy.polish import polish_voyage
from benchmarks.reference_energy.search import build_time_graph, energy_search

HERE = pathlib.Path(__file__).resolve().parent
BASELINES = HERE.parent / "baselines"
CODE_FILES = (
    *sorted(HERE.glob("*.py")),
    BASELINES / "reference_cost.py",
    BASELINES / "reference_energy.py",
    BASELINES / "speed_profile.py",
    *(HERE.parent / "reference" / name for name in ("lattice.py", "coast.py", "search.py", "polish.py")),
)
DEFAULT_STEP_DEG = 0.05  # the lattice of benchmarks.reference: 0.1 deg misses Aegean channels
_CACHE_VERSION = "energy-reference-v1"

__all__ = ["energy_reference", "result_json", "cache_key", "search_box", "default_levels"]


def _cost_dict(res) -> dict:
    keys = ("S", "T", "C", "energy_MWh", "fuel_t", "co2_t", "length_nm")
    return {k: (None if res[k] is None else float(res[k])) for k in keys}


def cache_key(einputs, scenario_bytes: bytes, options: dict) -> str:
    """Hash of the scenario, this code, the options and the input arrays."""
    h = hashlib.sha256(_CACHE_VERSION.encode())
    h.update(scenario_bytes)
    for path in CODE_FILES:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(json.dumps(options, sort_keys=True).encode())
    pb = einputs.problem
    for arr in (pb.x, pb.y, pb.hours, pb.values, pb.start, pb.end):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(repr((pb.geometry, pb.speed, pb.alpha, pb.model, pb.samples_per_leg, pb.departure_offset_hours)).encode())
    h.update(np.asarray([pb.Zw, pb.Zv], float).tobytes())
    for p in einputs.inputs.polygons:
        h.update(shapely.to_wkb(shapely.normalize(p), output_dimension=2))
    h.update(repr(einputs.voyage).encode())
    return h.hexdigest()[:24]


def search_box(einputs) -> tuple:
    """(xmin, xmax, ymin, ymax) of the lattice: the start/end box padded on
    every side by its own span (at least 4 L_d), inside the field's extent."""
    pb = einputs.problem
    lo, hi = np.minimum(pb.start, pb.end), np.maximum(pb.start, pb.end)
    per_nm = 1.0 / NM_PER_DEG if pb.geometry == "sphere" else 1.0
    pad = max(float(np.max(hi - lo)), 4.0 * einputs.inputs.spacing * per_nm)
    xmin, xmax, ymin, ymax = einputs.inputs.extent
    box = (max(xmin, lo[0] - pad), min(xmax, hi[0] + pad), max(ymin, lo[1] - pad), min(ymax, hi[1] + pad))
    return tuple(float(v) for v in box)


def _refusal(einputs, shortest_nm, v_max, arrival, wall) -> dict:
    pb = einputs.problem
    needed = shortest_nm / arrival if arrival and math.isfinite(shortest_nm) else math.inf
    why = (
        "no open-water lattice path joins the start to the end"
        if not math.isfinite(shortest_nm)
        else f"the arrival {arrival:.2f} h after departure needs {needed:.2f} kn over the shortest open-water "
        f"lattice route ({shortest_nm:.1f} nm), above v_max = {v_max:g} kn"
    )
    route = np.vstack([pb.start, pb.end])
    res = voyage_cost(pb, einputs.voyage, route, [v_max])
    return {
        "route": route,
        "speeds_kn": np.array([v_max]),
        "eta_hours": res["eta_hours"],
        "cost": _cost_dict(res),
        "feasible": False,
        "reasons": [why],
        "wall_seconds": wall,
    }


def default_levels(v_min: float, v_max: float, most: int = 9) -> tuple:
    """Speed levels of the search: every whole knot in [v_min, v_max] and the
    two ends, or ``most`` evenly spaced levels when that would be more."""
    whole = np.arange(math.ceil(v_min), math.floor(v_max) + 1, dtype=float)
    levels = np.unique(np.concatenate([[v_min], whole, [v_max]]))
    if levels.size > most:
        levels = np.linspace(v_min, v_max, most)
    return tuple(float(v) for v in levels)


def _lattice_graph(einputs, lattice_step, cache_dir, use_cache):
    """The coast index, the open-water lattice and its time graph (start and end joined in)."""
    pb, spacing = einputs.problem, einputs.inputs.spacing
    coast = CoastIndex(einputs.inputs.polygons, tile=4.0 * lattice_step)
    box = search_box(einputs)
    lattice = build_lattice(
        pb.geometry,
        einputs.inputs.polygons,
        coast,
        box,
        lattice_step,
        2.0 * spacing,
        0.5 * spacing,
        cache_dir=cache_dir,
        use_cache=use_cache,
    )
    graph = build_time_graph(pb, lattice, coast, 0.5 * spacing, 2.0 * spacing)
    info = {
        "step": lattice_step,
        "box": box,
        "nodes": lattice.n_nodes,
        "edges": int(graph.dst.size),
        "cache_hit": lattice.cache_hit,
    }
    return coast, graph, info


def _search_details(found, levels, bucket_hours) -> dict:
    return {
        "found": found.found,
        "S": found.S,
        "arrival_hours": found.arrival_hours,
        "labels": found.labels,
        "expanded": found.expanded,
        "priced_legs": found.priced_legs,
        "points": int(found.route.shape[0]),
        "levels": list(levels),
        "bucket_hours": bucket_hours,
        "shortest_lattice_nm": found.shortest_nm,
    }


def _candidates(einputs, graph, found) -> list:
    """(name, route, speeds) to polish: the search's voyage, and the shortest
    lattice route at the constant speed that meets the arrival on it."""
    pb = einputs.problem
    out = [("search", found.route, found.speeds_kn)]
    short = graph.shortest_route()
    if short is not None and (short.shape != found.route.shape or not np.allclose(short, found.route)):
        short[0], short[-1] = pb.start, pb.end
        v = min(max(graph.to_end_nm[graph.start_id] / einputs.arrival_hours, einputs.v_min), einputs.v_max)
        out.append(("shortest", short, np.full(short.shape[0] - 1, v)))
    return out


def _checked(einputs, coast, route, speeds) -> dict:
    """The exact verdict on a voyage: cost, feasibility, reasons and the waypoint rule."""
    pb = einputs.problem
    res = voyage_cost(pb, einputs.voyage, route, speeds)
    rule = waypoint_rule_violations(pb, coast, route, einputs.inputs.spacing)
    legs = res["leg_length_nm"]
    return {
        "route": np.asarray(route),
        "speeds_kn": np.asarray(speeds),
        "eta_hours": res["eta_hours"],
        "cost": _cost_dict(res),
        "feasible": bool(res["feasible"]),
        "reasons": res["reasons"],
        "waypoint_rule": {
            "ok": not rule,
            "violations": rule,
            "min_leg_nm": float(legs.min()),
            "max_leg_nm": float(legs.max()),
        },
    }


def _polish_candidates(einputs, coast, candidates, polish_seconds, log) -> tuple:
    """Polish every candidate voyage (the budget shared) and keep the best
    that is feasible and keeps the waypoint rule: (its checked result,
    details of every candidate, the one chosen and its constant-speed figures)."""
    pb = einputs.problem
    best, details = None, {"candidates": {}}
    for name, route, speeds in candidates:
        info = {}
        if polish_seconds > 0:
            route, speeds, info = polish_voyage(
                pb,
                einputs.voyage,
                coast,
                route,
                speeds,
                einputs.inputs.spacing,
                einputs.v_min,
                einputs.v_max,
                einputs.arrival_hours,
                time_limit_s=polish_seconds / len(candidates),
                log=log,
            )
        checked = _checked(einputs, coast, route, speeds)
        details["candidates"][name] = {
            "S": checked["cost"]["S"],
            "feasible": checked["feasible"],
            "rule_ok": checked["waypoint_rule"]["ok"],
            **{k: v for k, v in info.items() if k != "constant"},
        }
        key = (not (checked["feasible"] and checked["waypoint_rule"]["ok"]), checked["cost"]["S"])
        if best is None or key < best[0]:
            best = (key, name, checked, info.get("constant"))
    _, details["chosen"], checked, constant = best
    if constant is not None:
        details["constant_speed"] = constant
    return checked, details


def energy_reference(
    einputs,
    lattice_step=None,
    bucket_hours=0.5,
    levels=None,
    polish_seconds=240.0,
    dominance=True,
    cache_dir=CACHE_DIR,
    use_cache=True,
    log=None,
) -> dict:
    """Route and leg speeds the reference finds, checked exactly. Returns a
    dict: route (m, 2), speeds_kn (m - 1,), eta_hours, cost {S, T, C,
    energy_MWh, fuel_t, co2_t, length_nm}, feasible, reasons, waypoint_rule,
    wall_seconds and per-stage details (lattice, search, each polished
    candidate, the constant-speed figures on the final route)."""
    t0 = time.perf_counter()
    pb, voyage, spacing, arrival = einputs.problem, einputs.voyage, einputs.inputs.spacing, einputs.arrival_hours
    if lattice_step is None:
        lattice_step = DEFAULT_STEP_DEG if pb.geometry == "sphere" else spacing / 4.0
    levels = default_levels(einputs.v_min, einputs.v_max) if levels is None else tuple(levels)
    coast, graph, lattice_info = _lattice_graph(einputs, lattice_step, cache_dir, use_cache)
    details = {"lattice": lattice_info, "stages": {"lattice_s": time.perf_counter() - t0}}
    found = energy_search(
        pb, voyage, graph, levels=levels, arrival_hours=arrival, bucket_hours=bucket_hours, dominance=dominance, log=log
    )
    details["search"] = _search_details(found, levels, bucket_hours)
    details["stages"]["search_s"] = found.seconds
    if not found.found:
        out = _refusal(einputs, found.shortest_nm, einputs.v_max, arrival, time.perf_counter() - t0)
        out["waypoint_rule"] = {"ok": False, "violations": []}
        return {**out, **details}
    t = time.perf_counter()
    checked, polished = _polish_candidates(einputs, coast, _candidates(einputs, graph, found), polish_seconds, log)
    details.update(polished)
    details["stages"]["polish_s"] = time.perf_counter() - t
    return {**checked, "wall_seconds": time.perf_counter() - t0, **details}


def result_json(result: dict, source="") -> dict:
    """The JSON object the command writes."""
    out = {
        "route": np.asarray(result["route"]).tolist(),
        "speeds_kn": np.asarray(result["speeds_kn"]).tolist(),
        "eta_hours": np.asarray(result["eta_hours"]).tolist(),
        "cost": result["cost"],
        "feasible": result["feasible"],
        "reasons": list(result["reasons"]),
        "wall_seconds": result["wall_seconds"],
        "waypoint_rule": result["waypoint_rule"],
        "optimiser": "benchmarks.reference_energy (time-expanded lattice search + waypoint/speed polish, "
        "NumPy reference energy)",
    }
    for key in ("lattice", "search", "candidates", "chosen", "constant_speed", "stages"):
        if key in result:
            out[key] = result[key]
    if source:
        out["scenario"] = source
    return _plain(out)


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
