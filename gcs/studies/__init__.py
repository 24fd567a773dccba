"""Studies: DRCA against ORCA and no avoidance, and parameter/delay sweeps (docs/studies.md).

``encounters`` builds the seeded encounter sets, ``metrics`` measures a run tick by tick,
``compare`` flies sets with every method, ``sweep`` flies parameter grids, ``plots`` draws them.
"""
