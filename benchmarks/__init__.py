"""Benchmarks of the DEM core against the peer engines (not installed with the package)."""
