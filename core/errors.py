"""Exceptions raised by floesim, each naming what was wrong."""


class FloesimError(Exception):
    """Base class of floesim errors."""


class ConfigError(FloesimError, ValueError):
    """A configuration value is missing, misspelled, of the wrong type or out of range.

    The message starts with the full key (``run.dt: ...``).
    """


class FloeError(FloesimError, ValueError):
    """Bad floe input: invalid polygon, non-positive thickness, non-finite values."""


class InstabilityError(FloesimError, RuntimeError):
    """The run went unstable: non-finite state or a velocity above the configured bound.

    Carries the ``step``, model ``time`` (s) and offending ``floe_ids``; the output
    store written so far is flushed and closed before this is raised.
    """

    def __init__(self, message, *, step, time, floe_ids):
        super().__init__(message)
        self.step = step
        self.time = time
        self.floe_ids = list(floe_ids)
