"""The engine: stepper, hook phases, plugin loading, products, config composing and checking, checkpoints, CLI."""
