"""The output store (Zarr)."""
