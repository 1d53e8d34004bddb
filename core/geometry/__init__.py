"""Geometry kernels over flat vertex arrays (numba): polygons, contacts, grids, launching."""
