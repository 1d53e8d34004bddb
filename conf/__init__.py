"""Hydra configuration shipped with floesim."""
