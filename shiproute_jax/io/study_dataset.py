"""A study as an xarray Dataset (``shiproute sweep ... --out study.nc``, docs/cli.md).

Dimensions are the study's axes that are present, in the order alpha,
departure, member, arrival, then ``waypoint`` for the routes. Routes are
padded with NaN to the longest one; ``waypoints`` holds each route's count.
Coordinates: ``alpha``; ``departure`` (datetime64 when the scenario has a
departure date, else hours after its departure) with ``departure_hours``
beside it; ``member``; ``arrival`` (hours after each departure, the latest
arrival). With a power model the dataset adds ``energy_MWh``, ``fuel_t`` and
``co2_t``; with free speeds, ``route_speed_kn`` (the speed of the leg that
starts at each waypoint). Attributes record the scenario, the seed, the wall
time and the versions that made it.
"""

from __future__ import annotations

import datetime
import platform

import numpy as np

from .validate import describe_departure

SCALARS = {
    "S": ("total cost S = w_T T + w_C C + w_E E (the paper's w_T = alpha, w_C = 1 - alpha, w_E = 0)", ""),
    "T": ("voyage time", "hours"),
    "C": ("comfort cost", ""),
    "length_nm": ("route length", "nautical miles"),
}
VOYAGE_SCALARS = {
    "energy_MWh": ("propulsion energy", "MWh"),
    "fuel_t": ("fuel burnt (sfoc times energy)", "tonnes"),
    "co2_t": ("CO2 emitted (the fuel's carbon factor times fuel)", "tonnes"),
}


def study_dataset(study, problem, seed: int, reported_route=None):
    """The Dataset of ``study``; ``reported_route`` maps a route to the user's coordinates (default: as is)."""
    import xarray as xr

    dims, shape, coords = _axes(study, problem)
    entries = study.entries
    scalars = {**SCALARS, **{k: v for k, v in VOYAGE_SCALARS.items() if all(k in e.cost for e in entries)}}
    arrays = {
        name: (dims, np.array([e.cost[name] for e in entries]).reshape(shape), {"long_name": text, "units": unit})
        for name, (text, unit) in scalars.items()
    }
    arrays["feasible"] = (dims, np.array([e.feasible for e in entries]).reshape(shape))
    arrays["converged_round"] = (
        dims,
        np.array([-1 if e.converged_round is None else e.converged_round for e in entries], np.int32).reshape(shape),
        {"long_name": "main-phase round at which the problem's chains froze (-1: it used its whole budget)"},
    )
    arrays["proposals"] = (dims, np.array([e.proposals for e in entries], np.int64).reshape(shape))
    arrays.update(_routes(entries, dims, shape, problem, reported_route))
    return xr.Dataset(arrays, coords=coords, attrs=_attrs(study, problem, seed))


def _axes(study, problem):
    axes, dims, shape, coords = study.axes, [], [], {}
    if axes.alphas is not None:
        dims.append("alpha")
        shape.append(len(axes.alphas))
        coords["alpha"] = ("alpha", np.asarray(axes.alphas, np.float64))
    if axes.departure_hours is not None:
        hours = np.asarray(axes.departure_hours, np.float64)
        dims.append("departure")
        shape.append(hours.size)
        if problem.departure is not None:
            moments = problem.departure + (np.round(hours * 3600.0).astype(np.int64)).astype("timedelta64[s]")
            coords["departure"] = ("departure", moments.astype("datetime64[ns]"))
        else:
            coords["departure"] = ("departure", hours, {"units": "hours after the scenario's departure"})
        coords["departure_hours"] = ("departure", hours, {"units": "hours after the scenario's departure"})
    if axes.members is not None:
        dims.append("member")
        shape.append(len(axes.members))
        coords["member"] = ("member", np.asarray(axes.members, np.int32))
    if axes.arrival_hours is not None:
        dims.append("arrival")
        shape.append(len(axes.arrival_hours))
        coords["arrival"] = (
            "arrival",
            np.asarray(axes.arrival_hours, np.float64),
            {"units": "hours after departure", "long_name": "latest arrival"},
        )
    if not dims:
        raise ValueError("a study has at least one axis")
    return tuple(dims), tuple(shape), coords


def _routes(entries, dims, shape, problem, reported_route) -> dict:
    names = ("x", "y") if problem.geometry == "plane" else ("lon", "lat")
    units = "nautical miles" if problem.geometry == "plane" else "degrees"
    routes = [np.asarray(e.route if reported_route is None else reported_route(e.route), np.float64) for e in entries]
    width = max(r.shape[0] for r in routes)
    padded = np.full((len(routes), width, 2), np.nan)
    eta = np.full((len(routes), width), np.nan)
    for i, (route, entry) in enumerate(zip(routes, entries)):
        padded[i, : route.shape[0]] = route
        eta[i, : route.shape[0]] = entry.eta_hours
    route_dims = (*dims, "waypoint")
    route_shape = (*shape, width)
    speeds = {}
    if all(e.speeds is not None for e in entries):
        legs = np.full((len(routes), width), np.nan)
        for i, entry in enumerate(entries):
            legs[i, : len(entry.speeds)] = entry.speeds
        speeds["route_speed_kn"] = (
            route_dims,
            legs.reshape(route_shape),
            {"units": "knots", "long_name": "speed through the water of the leg that starts at the waypoint"},
        )
    return {
        **speeds,
        f"route_{names[0]}": (route_dims, padded[..., 0].reshape(route_shape), {"units": units}),
        f"route_{names[1]}": (route_dims, padded[..., 1].reshape(route_shape), {"units": units}),
        "route_eta_hours": (route_dims, eta.reshape(route_shape), {"units": "hours after departure"}),
        "waypoints": (
            dims,
            np.array([r.shape[0] for r in routes], np.int32).reshape(shape),
            {"long_name": "waypoints of each route (the rest is NaN padding)"},
        ),
    }


def _attrs(study, problem, seed: int) -> dict:
    from importlib.metadata import version

    import jax

    attrs = {
        "title": "shiproute_jax study",
        "scenario": str(problem.source),
        "geometry": problem.geometry,
        "seed": int(seed),
        "wall_seconds": float(study.wall_seconds),
        "chunks": int(study.chunks),
        "evaluations": int(study.evaluations),
        "axes": " x ".join(study.axes.present()),
        "shiproute_jax_version": version("shiproute_jax"),
        "jax_version": jax.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "created": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    if problem.departure is not None:
        attrs["scenario_departure"] = describe_departure(problem.departure, 0.0)
    return attrs


def write_study_netcdf(dataset, path) -> None:
    """Write ``dataset`` to the NetCDF file ``path`` (the caller stages it, see ``io.outputs``)."""
    dataset.to_netcdf(path)
