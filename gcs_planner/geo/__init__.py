"""Real geography: the local frame on WGS84 and DEM terrain (pyproj, rasterio).

The only part of the core that reads files other than JSON and uses projections:
`frame.py` (the scenario's azimuthal equidistant frame, vectorised), `dem.py` (a
DEM's window read once, sampled bilinearly in the local frame).
"""
