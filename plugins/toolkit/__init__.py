"""The plugin writer's toolkit: what processes share (rigid-body splitting and merged motion,
pair processes on collision's contacts, shapes, scalar forcing, ice growth).

A process imports the core and this toolkit, never another process.
"""
