"""The model: floe state, clock and schedules, domain, obstacles, forcing, initial floe fields."""
