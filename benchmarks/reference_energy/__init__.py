"""An independent reference for the energy objective: route and per-leg speeds.

``python -m benchmarks.reference_energy SCENARIO.toml --out ROUTE.json``: a
time-expanded search over (open-water lattice node, arrival-time bucket)
with a few speed levels, every edge priced by
``benchmarks.baselines.reference_energy`` at the hour it is sailed, then a
polish of the waypoints and the leg speeds together under the arrival and
the waypoint rule. ``shiproute_jax`` is used only to read a scenario's
inputs (field arrays, coast polygons, snapped ports). See README.md.
"""
