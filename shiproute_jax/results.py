"""What a solve returns: the result, the exact cost of one route, and the annealing's diagnostics.

Plain dataclasses of NumPy arrays and numbers (docs/cli.md gives the JSON
form of :class:`Result`); nothing here computes.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np


@dataclass
class Diagnostics:
    """What the tempering did, round by round (arrays are NumPy).

    best_energy: ``(rounds + 1, P)`` best kernel energy (S plus the land
      penalty) per problem after each round of the main phase.
    best_S: ``(rounds + refine_rounds + 2, P)`` the cost S of the best route
      that is provably clear of land, per problem, after each round of both
      phases, never rising (inf until there is one).
    refine_energy: ``(refine_rounds + 1, P)`` best energy in the refinement
      phase, which restarts from the best routes split to 2 L_d and holds every
      leg to 2 L_d, so its energies are those of reportable routes.
    acceptance, bump_acceptance: ``(rounds + refine_rounds, K)`` per temperature level (level 0 coldest).
    swap_acceptance: ``(rounds + refine_rounds, K-1)`` between neighbouring levels.
    temperatures: ``(rounds + refine_rounds + 1, K)`` the ladder of problem 0, relative to its scale.
    round_trips: total cold-hot-cold round trips over all chains.
    barrier: Lambda, the summed swap rejection of the last round (about
      ``2 Lambda + 1`` levels suit the problem).
    """

    best_energy: np.ndarray
    acceptance: np.ndarray
    bump_acceptance: np.ndarray
    swap_acceptance: np.ndarray
    temperatures: np.ndarray
    round_trips: int
    barrier: float
    proposals: int
    exact_evaluations: int
    compile_seconds: float
    kernel_seconds: float
    refine_energy: np.ndarray | None = None
    best_S: np.ndarray | None = None
    stage_seconds: dict = dataclass_field(default_factory=dict)
    converged: bool | None = None  # judged by ``assess_convergence`` after a solve (None: not judged)
    convergence_notes: list = dataclass_field(default_factory=list)
    loops: dict | None = None  # what ``straightening.remove_loops`` found and did (None: not run)
    lanes: list = dataclass_field(default_factory=list)  # problems each main-phase round ran (compaction)

    def summary(self) -> dict:
        return {
            "converged": self.converged,
            "convergence_notes": list(self.convergence_notes),
            "loops": dict(self.loops) if self.loops is not None else None,
            "round_trips": int(self.round_trips),
            "barrier": round(float(self.barrier), 4),
            "final_acceptance": [round(float(a), 3) for a in self.acceptance[-1]] if len(self.acceptance) else [],
            "final_swap_acceptance": [round(float(a), 3) for a in self.swap_acceptance[-1]]
            if len(self.swap_acceptance)
            else [],
            "proposals": int(self.proposals),
            "exact_evaluations": int(self.exact_evaluations),
            "compile_seconds": round(self.compile_seconds, 3),
            "kernel_seconds": round(self.kernel_seconds, 3),
            "stage_seconds": {k: round(float(v), 3) for k, v in self.stage_seconds.items()},
        }


@dataclass
class RouteCost:
    """Exact float64 evaluation of one unpadded route (and its legs' speeds).

    Hours are after departure, lengths in nm, speeds in knots through the
    water (before any speed loss), energy in MWh, power in kW, fuel and CO2
    in tonnes. The energy fields are None without a power model.
    """

    route: np.ndarray
    eta_hours: np.ndarray
    leg_length_nm: np.ndarray
    leg_cost: np.ndarray
    S: float
    T: float
    C: float
    length_nm: float
    inside_field: bool
    clear_of_land: bool
    member_S: np.ndarray | None = None  # (M,) the route's cost in each ensemble member, when the cost combines members
    blocked_legs: list = dataclass_field(default_factory=list)
    headway: bool = True  # the ship makes headway on every piece (currents)
    reasons: list = dataclass_field(default_factory=list)  # why it is infeasible, when it is
    speeds: np.ndarray | None = None  # (n-1,) each leg's speed through the water
    leg_hours: np.ndarray | None = None  # (n-1,)
    energy_MWh: float | None = None
    fuel_t: float | None = None
    co2_t: float | None = None
    leg_energy_MWh: np.ndarray | None = None  # (n-1,)
    on_time: bool = True  # arrives no later than the arrival time (True without one)
    within_limits: bool = True  # no piece sampled above a weather limit (True without limits)
    speeds_in_range: bool = True  # every leg's speed within the speed range (True without one)
    pieces: dict | None = None  # per piece (n-1, Q): start_hours, power_kW, water_kn, wave_height_m, wind_ms

    @property
    def feasible(self) -> bool:
        return bool(
            self.inside_field
            and self.clear_of_land
            and self.headway
            and self.on_time
            and self.within_limits
            and self.speeds_in_range
        )

    @property
    def leg_power_kW(self) -> np.ndarray | None:
        """Each leg's mean power (its energy over its hours), or None without a power model."""
        if self.leg_energy_MWh is None or self.leg_hours is None:
            return None
        return 1000.0 * self.leg_energy_MWh / np.where(self.leg_hours > 0, self.leg_hours, 1.0)

    def cost_dict(self) -> dict:
        cost = {"S": self.S, "T": self.T, "C": self.C, "length_nm": self.length_nm}
        if self.energy_MWh is not None:
            cost.update(energy_MWh=self.energy_MWh, fuel_t=self.fuel_t, co2_t=self.co2_t)
        return cost


@dataclass
class Result:
    """The outcome of :func:`solve` (see docs/cli.md for its JSON form)."""

    route: np.ndarray
    eta_hours: np.ndarray
    cost: dict
    feasible: bool
    initial_routes: int
    evaluations: int
    wall_seconds: float
    seed: int
    leg_length_nm: np.ndarray
    leg_cost: np.ndarray
    families: list
    best_family: str
    diagnostics: Diagnostics
    initial_polylines: list
    warnings: list = dataclass_field(default_factory=list)
    snapped: list = dataclass_field(default_factory=list)
    alpha: float = 0.5
    ensemble: dict | None = None  # {"mode", "members", "weights", "member_S"} when the cost combines ensemble members
    reasons: list = dataclass_field(default_factory=list)  # why the route is infeasible (empty when feasible)
    speeds_kn: np.ndarray | None = None  # (n-1,) each leg's speed through the water, when the speeds are free
    objective: dict | None = None  # {"time", "comfort", "energy"} weights of an [objective]
    arrival_hours: float | None = None  # the latest arrival, hours after departure
    exact: RouteCost | None = None  # the reported route's exact evaluation (per-leg and per-piece facts)

    def to_json(self) -> dict:
        voyage = {}
        if self.speeds_kn is not None:
            voyage["speeds_kn"] = [float(v) for v in self.speeds_kn]
        if self.objective is not None:
            voyage["objective"] = dict(self.objective)
        if self.arrival_hours is not None:
            voyage["arrival_hours"] = float(self.arrival_hours)
        return {
            "route": self.route.tolist(),
            "eta_hours": self.eta_hours.tolist(),
            "cost": {k: float(v) for k, v in self.cost.items()},
            "feasible": bool(self.feasible),
            "initial_routes": int(self.initial_routes),
            "evaluations": int(self.evaluations),
            "wall_seconds": float(self.wall_seconds),
            "seed": int(self.seed),
            "alpha": None if self.objective is not None else float(self.alpha),  # [objective] replaces alpha
            "best_family": self.best_family,
            "families": self.families,
            "snapped": self.snapped,
            "warnings": self.warnings,
            "diagnostics": self.diagnostics.summary(),
            **voyage,
            **({"ensemble": self.ensemble} if self.ensemble is not None else {}),
            **({} if self.feasible else {"reasons": list(self.reasons) or ["no feasible route was found"]}),
        }
