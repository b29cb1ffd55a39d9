"""What a study gives back: an entry per problem, the study, and a chunk's outcome as exact JSON-ready records.

:class:`StudyEntry` and :class:`ChunkOutcome` turn into plain values and
back unchanged (floats round-trip through JSON exactly), so a chunk kept on
disk (:mod:`shiproute_jax.io.study_chunks`) gives the same study as one
solved in this process (docs/studies.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import NamedTuple

import numpy as np


@dataclass
class StudyEntry:
    """The best route found for one (alpha, departure, member) of a study.

    ``departure_offset_hours`` is on the field's own time axis (as
    ``Problem.departure_offset_hours``); ``converged_round`` is the main-phase
    round at which the best family's chains froze (None: it used its whole
    budget) and ``proposals`` the waypoint proposals made for it (all families).
    """

    alpha: float
    departure_offset_hours: float
    route: np.ndarray
    eta_hours: np.ndarray
    cost: dict
    feasible: bool
    family: str
    member: int | None = None  # the ensemble member optimised alone (sweep_members)
    member_S: list | None = None  # the route's cost in every member, for an ensemble problem
    converged_round: int | None = None
    proposals: int = 0
    borrowed_from: int | None = None  # the neighbouring entry whose route this is, when it was cheaper here
    arrival_hours: float | None = None  # the latest arrival, hours after departure (an arrival axis, or the scenario's)
    speeds: np.ndarray | None = None  # (n - 1,) each leg's speed through the water, when the speeds are free
    reasons: list = dataclass_field(default_factory=list)  # why the route is infeasible, when it is

    def record(self) -> dict:
        """Every field as JSON-ready values that :meth:`from_record` turns back into the same entry."""
        record = {name: _plain(getattr(self, name)) for name in self.__dataclass_fields__}
        for name in _ARRAY_FIELDS:
            if record[name] is not None:
                record[name] = np.asarray(record[name], np.float64).tolist()
        record["cost"] = {k: float(v) for k, v in self.cost.items()}
        if self.member_S is not None:
            record["member_S"] = [float(v) for v in self.member_S]
        record["reasons"] = [str(reason) for reason in self.reasons]
        return record

    @classmethod
    def from_record(cls, record: dict) -> StudyEntry:
        values = dict(record)
        for name in _ARRAY_FIELDS:
            if values[name] is not None:
                values[name] = np.asarray(values[name], np.float64).reshape((-1, 2) if name == "route" else (-1,))
        return cls(**values)

    def to_json(self) -> dict:
        extra = {}
        if self.member is not None:
            extra["member"] = int(self.member)
        if self.member_S is not None:
            extra["member_S"] = [float(v) for v in self.member_S]
        if self.arrival_hours is not None:
            extra["arrival_hours"] = float(self.arrival_hours)
        if self.speeds is not None:
            extra["speeds_kn"] = [float(v) for v in self.speeds]
        if not self.feasible:
            extra["reasons"] = [str(reason) for reason in self.reasons]
        return {
            "alpha": float(self.alpha),
            **extra,
            "departure_offset_hours": float(self.departure_offset_hours),
            "route": self.route.tolist(),
            "eta_hours": self.eta_hours.tolist(),
            "cost": {k: float(v) for k, v in self.cost.items()},
            "feasible": bool(self.feasible),
            "family": self.family,
            "converged_round": None if self.converged_round is None else int(self.converged_round),
            "proposals": int(self.proposals),
            "borrowed_from": None if self.borrowed_from is None else int(self.borrowed_from),
        }


_ARRAY_FIELDS = ("route", "eta_hours", "speeds")


def _plain(value):
    """A NumPy scalar as the Python number it holds (JSON takes no ``np.int64``); anything else as it is."""
    return value.item() if isinstance(value, np.generic) else value


@dataclass
class StudyAxes:
    """The axes a study spans (None: not an axis, the scenario's value holds).

    ``departure_hours`` are hours after the scenario's departure.
    """

    alphas: list | None = None
    departure_hours: list | None = None
    members: list | None = None
    arrival_hours: list | None = None  # hours after departure

    def present(self) -> list[str]:
        names = (
            ("alpha", self.alphas),
            ("departure", self.departure_hours),
            ("member", self.members),
            ("arrival", self.arrival_hours),
        )
        return [name for name, values in names if values is not None]


@dataclass
class Study:
    """Entries in axis order (alpha outermost, then departure, then member, then arrival), and what the study cost."""

    entries: list
    wall_seconds: float
    evaluations: int
    diagnostics: object
    axes: StudyAxes = dataclass_field(default_factory=StudyAxes)
    chunks: int = 1
    timings: list = dataclass_field(default_factory=list)  # per chunk solved (not those resumed): its TaskTiming

    def results_json(self) -> list:
        return [entry.to_json() for entry in self.entries]

    def pareto(self) -> np.ndarray:
        """``(n, 2)`` voyage time (h) against comfort for each entry, in entry order."""
        return np.array([[e.cost["T"], e.cost["C"]] for e in self.entries])


class ChunkOutcome(NamedTuple):
    """One chunk's entries, its evaluations, and the optimiser's diagnostics (None once kept on disk)."""

    entries: list
    evaluations: int
    diagnostics: object = None

    def record(self) -> dict:
        """The chunk as JSON-ready values, exact (floats round-trip); diagnostics are not kept."""
        return {"evaluations": int(self.evaluations), "entries": [entry.record() for entry in self.entries]}

    @classmethod
    def from_record(cls, record: dict) -> ChunkOutcome:
        return cls([StudyEntry.from_record(entry) for entry in record["entries"]], int(record["evaluations"]))
