"""The engine: stepper, hook phases, plugin loading, products, config checking, checkpoints, CLI."""
