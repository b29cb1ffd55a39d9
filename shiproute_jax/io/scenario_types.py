"""The validated scenario as frozen dataclasses (docs/scenario.md): what ``io.scenario`` reads a TOML file into."""

from __future__ import annotations

import dataclasses
import pathlib
from dataclasses import dataclass

import numpy as np

from .validate import DEFAULT_SAMPLES_PER_LEG

GEOMETRIES = ("plane", "sphere")
COMFORT_MODELS = ("linear", "beam")
BUILTIN_COASTLINES = ("aegean",)
SPEED_LOSS_MODELS = ("none", "kwon")
SHIP_LOADINGS = ("laden", "ballast")
SHIP_HULLS = ("general", "container")
POWER_MODELS = ("swopp3",)
# IMO's CO2 conversion factors (t CO2 per t of fuel), MEPC.308(73).
FUEL_CO2_FACTORS = {"HFO": 3.114, "LFO": 3.151, "MDO": 3.206, "LNG": 2.750, "methanol": 1.375}
DEFAULT_SFOC_G_PER_KWH = 190.0
# SWOPP3's 88 m general cargo ship (no sails): P in kW with the speed through the water in m/s.
SWOPP3_COEFFICIENTS = {"K_h": 969.0 / 226.0, "K_a": 0.153125, "A_w": 11.1395, "K_w": 125.0 / 432.0}


@dataclass(frozen=True)
class PowerSpec:
    """A power model (scenario key ``ship.power``; docs/model.md, Power).

    ``model`` is one of ``POWER_MODELS``; the four coefficients of its closed
    form default to the SWOPP3 benchmark ship's.
    """

    model: str = "swopp3"
    K_h: float = SWOPP3_COEFFICIENTS["K_h"]
    K_a: float = SWOPP3_COEFFICIENTS["K_a"]
    A_w: float = SWOPP3_COEFFICIENTS["A_w"]
    K_w: float = SWOPP3_COEFFICIENTS["K_w"]


@dataclass(frozen=True)
class ObjectiveSpec:
    """The objective's weights (scenario table ``[objective]``): ``S = time T + comfort C + energy E``.

    Per hour, per unit of C and per MWh; the paper's objective is ``alpha``
    and ``1 - alpha`` on time and comfort (no ``[objective]`` table).
    """

    time: float = 0.0
    comfort: float = 0.0
    energy: float = 0.0


@dataclass(frozen=True)
class LimitsSpec:
    """Weather limits (scenario table ``[limits]``): a route that meets a sea or a wind above one is infeasible.

    ``max_wave_height`` in m (significant height), ``max_wind`` in m/s; None: no limit.
    """

    max_wave_height: float | None = None
    max_wind: float | None = None

    @property
    def any(self) -> bool:
        return self.max_wave_height is not None or self.max_wind is not None


@dataclass(frozen=True)
class FieldSpec:
    """Where the forecast comes from: a file, or a uniform field given inline.

    Attributes:
      file: absolute path of the field file (NetCDF), or None for inline.
      wave: inline uniform wave propagation vector (east, north), m; |w| = Hs.
      wind: inline uniform wind (east, north), m/s; None means no wind.
      ensemble: for a file with a member (or number) dimension, what is
        optimised: "mean" (the expected cost, the default when None), "worst" (the
        largest cost over the members) or an integer member index (that
        member alone).
      member_weights: optional member probabilities for "mean" (and which
        members count for "worst": those of non-zero weight).
      current: inline uniform current (east, north), knots, the direction
        the water moves TO (docs/model.md, Currents); only with an inline ``wave``.
      current_file: absolute path of the ``[currents]`` file, or None.
        Without either, currents come from ``file`` when it holds them.
      builtin: the name of the shipped forecast ``file`` is (``[field] builtin``), or None.
    """

    file: pathlib.Path | None
    wave: tuple[float, float] | None
    wind: tuple[float, float] | None
    ensemble: str | int | None = None
    member_weights: tuple[float, ...] | None = None
    current: tuple[float, float] | None = None
    current_file: pathlib.Path | None = None
    builtin: str | None = None


@dataclass(frozen=True)
class ShipSpec:
    """The ship (scenario table ``[ship]``; docs/model.md, Speed loss).

    Attributes:
      speed_loss: the speed-loss model in waves and wind, one of
        ``SPEED_LOSS_MODELS``; "none" keeps the paper's constant speed.
      length_m: length between perpendiculars (waterline length), m, in (10, 500].
      block_coefficient: C_B, in [0.5, 0.9] (the range of Kwon's 2008 tables).
      displacement_m3: volume of displacement, m^3, > 0.
      loading: "laden" or "ballast".
      hull: "general" (tankers, bulk carriers, general cargo) or "container".
    The particulars are what Kwon's (2008) model needs; other models may use
    a subset.
      power: the power model (:class:`PowerSpec`), or None: no energy is priced.
      sfoc: specific fuel oil consumption, g/kWh (fuel = sfoc E / 1000 t, E in MWh).
      fuel: one of ``FUEL_CO2_FACTORS`` (CO2 = factor x fuel).
      speed_range: ``(v_min, v_max)`` knots: each leg's speed through the water
        is then a choice of the optimiser; None: every leg at the scenario's speed.
    """

    speed_loss: str = "none"
    length_m: float = 150.0
    block_coefficient: float = 0.70
    displacement_m3: float = 20000.0
    loading: str = "laden"
    hull: str = "general"
    power: PowerSpec | None = None
    sfoc: float = DEFAULT_SFOC_G_PER_KWH
    fuel: str = "HFO"
    speed_range: tuple[float, float] | None = None

    @property
    def fuel_factor(self) -> float:
        """t of CO2 per t of the ship's fuel."""
        return FUEL_CO2_FACTORS[self.fuel]


@dataclass(frozen=True)
class ObstacleSpec:
    """Obstacles: a GeoJSON file or a shipped coastline, grown by ``clearance``.

    Attributes:
      file: absolute path of a GeoJSON file, or None.
      clearance: nm (>= 0) by which every polygon is grown.
      snap: move a start/end inside an obstacle to the nearest open water.
      builtin: name of a shipped coastline (one of ``BUILTIN_COASTLINES``).
    Exactly one of ``file`` and ``builtin`` is set.
    """

    file: pathlib.Path | None
    clearance: float
    snap: bool
    builtin: str | None


@dataclass(frozen=True)
class Scenario:
    """A validated routing problem (docs/scenario.md).

    Positions are (x, y) nm on the plane or (lon, lat) degrees on the sphere;
    ``speed`` in knots; ``spacing`` in nm; ``samples_per_leg`` is the
    quadrature ``Q`` of docs/model.md, Quadrature; ``departure`` is ``datetime64[s]``
    (UTC when the input carried a time zone) or None. ``Zw`` and ``Zv`` are
    read-only ``(2, 2)`` float64 arrays. ``optimiser`` holds only the keys the
    user gave, already checked. Build variants with :func:`with_overrides`.
    """

    source: str
    geometry: str
    start: tuple[float, float]
    end: tuple[float, float]
    speed: float
    alpha: float
    departure: np.datetime64 | None
    comfort_model: str
    Zw: np.ndarray
    Zv: np.ndarray
    field: FieldSpec
    obstacles: ObstacleSpec | None
    spacing: float
    capacity: int
    optimiser: dict
    samples_per_leg: int = DEFAULT_SAMPLES_PER_LEG
    ship: ShipSpec = ShipSpec()
    arrival: np.datetime64 | float | None = None  # the latest arrival: a date-time, or hours after departure
    objective: ObjectiveSpec | None = None  # None: the paper's alpha
    limits: LimitsSpec = LimitsSpec()

    # Arrays make the generated __eq__/__hash__ unusable.
    def __eq__(self, other):
        if not isinstance(other, Scenario):
            return NotImplemented
        for item in dataclasses.fields(self):
            mine, theirs = getattr(self, item.name), getattr(other, item.name)
            if isinstance(mine, np.ndarray) or isinstance(theirs, np.ndarray):
                if not np.array_equal(mine, theirs):
                    return False
            elif mine != theirs:
                return False
        return True

    def __hash__(self):
        return hash((self.source, self.geometry, self.start, self.end, self.speed, self.alpha))
