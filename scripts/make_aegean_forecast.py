"""Regenerate shiproute_jax/data/aegean_forecast.nc, the synthetic field-test forecast.

    python scripts/make_aegean_forecast.py   # [--out PATH] [--seed N]

Grid 0.1 deg over lon 22.0..28.5 E, lat 34.8..41.2 N, 0..120 h every 3 h from
scripts.synthetic_forecast.DEFAULT_DEPARTURE; land from the shipped
GSHHS-h subset (shiproute_jax/data/aegean_coast.geojson). Needs no optional
package and no network.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

# Run from a checkout without installing: put the repository root first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scripts.synthetic_forecast import (  # noqa: E402
    AEGEAN_HOURS,
    AEGEAN_LAT,
    AEGEAN_LON,
    aegean_forecast,
    write_forecast,
)
from shiproute_jax.io.coastline import load_builtin  # noqa: E402

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "shiproute_jax" / "data" / "aegean_forecast.nc"
PROBES = {
    "Thermaikos Gulf": (22.8, 40.4),
    "North Aegean": (24.5, 39.5),
    "Cyclades (Mykonos-Ikaria)": (25.8, 37.5),
    "Sea of Crete": (25.0, 35.9),
    "off Agios Nikolaos": (25.8, 35.3),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    t0 = time.perf_counter()
    ds = aegean_forecast(load_builtin("aegean"), AEGEAN_LON, AEGEAN_LAT, AEGEAN_HOURS, seed=args.seed)
    ds.attrs["history"] = "scripts/make_aegean_forecast.py: " + ds.attrs["history"]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_forecast(ds, args.out)
    elapsed = time.perf_counter() - t0

    speed = np.hypot(ds["u10"], ds["v10"])
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.3f} MB) in {elapsed:.1f} s")
    print(
        f"  grid {ds.sizes['longitude']} lon x {ds.sizes['latitude']} lat x {ds.sizes['time']} times, "
        f"{str(ds.time.values[0])[:16]} .. {str(ds.time.values[-1])[:16]}"
    )
    print(
        f"  land cells {float(ds['VHM0'].isel(time=0).isnull().mean()):.1%}; "
        f"wind {float(speed.min()):.1f}..{float(speed.max()):.1f} m/s; "
        f"Hs {float(ds['VHM0'].min()):.2f}..{float(ds['VHM0'].max()):.2f} m"
    )
    print("  at departure:")
    for name, (lon, lat) in PROBES.items():
        p = ds.isel(time=0).sel(longitude=lon, latitude=lat, method="nearest")
        print(
            f"    {name:27s} {lat:.1f}N {lon:.1f}E  Hs {float(p.VHM0):4.2f} m from {float(p.VMDR):5.1f} deg, "
            f"wind {float(np.hypot(p.u10, p.v10)):4.1f} m/s"
        )


if __name__ == "__main__":
    main()
