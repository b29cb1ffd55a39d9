"""A study's entries repaired by their neighbours: the next alpha, departure, member or arrival has nearly the same optimum."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .evaluation import evaluate_exact

NEIGHBOUR_PASSES = 4  # passes of borrowing; a good route travels one step along an axis per pass


def borrow_from_neighbours(problem, entries: list, combos: list, shape: tuple, weightings=None) -> None:
    """Each entry takes its neighbours' routes along every axis when one of them is cheaper for it.

    ``entries`` (``studies.StudyEntry``, changed in place) and ``combos``
    (``(alpha, departure, weighting index, arrival)`` each) are in axis order,
    ``shape`` the length of each axis; ``weightings`` the member weightings
    a weighting index picks (None: the problem's own).

    Neighbouring problems of a study (the next alpha, departure or member) have
    nearly the same optimum, so a chain that got stuck (seen: 6 of 1024 beam
    alphas, up to 74 % above the closed form while their neighbours were
    within 1e-4) is repaired by re-pricing the neighbours' routes exactly,
    with its own alpha, departure and member. Repeated passes carry a route
    along an axis. A borrowed route keeps the neighbour's family and says
    where it came from (``borrowed_from``).
    """
    strides = [int(np.prod(shape[axis + 1 :])) for axis in range(len(shape))]
    # A neighbour's route is priced again only once it has changed: the entry
    # itself can only have become cheaper since, so an unchanged neighbour
    # that did not beat it still would not.
    version = [0] * len(entries)
    priced = {}
    for _ in range(NEIGHBOUR_PASSES):
        changed = False
        for i in range(len(entries)):
            where = np.unravel_index(i, shape)
            for axis, stride in enumerate(strides):
                for step in (-1, 1):
                    j = i + step * stride
                    if 0 <= where[axis] + step < shape[axis] and priced.get((i, j)) != version[j]:
                        priced[i, j] = version[j]
                        if _borrow(problem, weightings, entries, combos, i, j):
                            version[i] += 1
                            changed = True
        if not changed:
            return


def _borrow(problem, weightings, entries: list, combos: list, i: int, j: int) -> bool:
    """Entry ``i`` takes entry ``j``'s route when it is cheaper for ``i``'s problem; whether it did."""
    alpha, departure, w, arrival = combos[i]
    weights = None if weightings is None else weightings[w]
    cost = evaluate_exact(
        problem,
        entries[j].route,
        alpha=alpha,
        departure_offset=departure,
        member_weights=weights,
        speeds=entries[j].speeds,
        arrival_hours=arrival,
    )
    mine = entries[i]
    better = cost.feasible and not mine.feasible
    if not better and not (cost.feasible == mine.feasible and cost.S < mine.cost["S"] - 1e-9 * abs(mine.cost["S"])):
        return False
    entries[i] = replace(
        mine,
        route=cost.route,
        eta_hours=cost.eta_hours,
        cost=cost.cost_dict(),
        feasible=cost.feasible,
        family=entries[j].family,
        member_S=None if cost.member_S is None else list(cost.member_S),
        borrowed_from=j,
        speeds=entries[j].speeds,
        reasons=list(cost.reasons),
    )
    return True
