"""Products: what one process hands to another, declared and checked once at start.

A process declares on its class (or as properties that read its parameters)

* ``provides``: the product types it makes, e.g. ``(Contacts,)``;
* ``needs``: :class:`Need` items, e.g. ``(Need(Contacts, every_step=True, before=True),)``;
* ``reads`` / ``writes``: the per-floe fields (``state.fields`` names) it reads and writes;
* ``parts``: objects of its own that declare ``needs`` too (fracture's criterion).

Before any ``floesim_initialize``, :class:`ProductBoard` asks each provider for
its product objects (``plugin.make_products(simulation)`` returning
``{type: object}``), then checks every need: a provider is present, runs
before the consumer if asked, on every step if asked.  An unmet need stops
the start with a :class:`~floesim.errors.ConfigError` naming the consumer, the
product and what to change; an unmet optional need hands over ``None`` (the
consumer has a fallback, e.g. its own contact search).  A consumer takes
its products by type with ``simulation.products.get(self, Contacts)``, never by a
process's config key, a side table or a private attribute.

The product types the built-in processes exchange are defined here, in the
core, so that provider and consumer depend on the core only:

* :class:`Contacts` (collision): the contact regions of the latest force evaluation;
* :class:`CellGrid` (grid): the Eulerian cell layout the diagnostics use;
* :class:`AirTemperature` (thermodynamics): where the air freezes the ocean;
* :class:`FloeSizeLimit` (small_floes): the area below which floes are not resolved.

A plugin writer may define new product types anywhere (any class); the
board matches them by identity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from floesim.errors import ConfigError
from floesim.model.clock import IterationInterval


@dataclass(frozen=True)
class Need:
    """One product a process needs.

    :param product: the product type
    :param before: the provider must come before the consumer in ``pipeline``
        (it makes the product earlier in each phase of a step)
    :param every_step: the provider must run on every step (``every: 1``)
    :param optional: an unmet need hands over ``None`` instead of stopping the start
    :param why: a few words for the error message (``"it reads that step's contacts"``)
    """

    product: type
    before: bool = False
    every_step: bool = False
    optional: bool = False
    why: str = ""


class ProductBoard:
    """The products of one simulation: who provides what, and what each consumer was handed."""

    def __init__(self):
        self._providers: dict[type, Any] = {}
        self._objects: dict[type, Any] = {}
        self._handed: dict[tuple[int, type], Any] = {}
        self._users: dict[type, list[str]] = {}

    @classmethod
    def build(cls, simulation) -> "ProductBoard":
        """Collect the pipeline's products and check every need (see the module docstring)."""
        board = cls()
        plugins = simulation.plugins
        for plugin in plugins:
            for product in getattr(plugin, "provides", ()):
                if product in board._providers:
                    raise ConfigError(f"pipeline: {plugin.key} and {board._providers[product].key} both provide "
                                      f"{product.__name__}; keep one")
                board._providers[product] = plugin
        for plugin in plugins:
            declared = tuple(getattr(plugin, "provides", ()))
            if not declared:
                continue
            made = plugin.make_products(simulation)
            if set(made) != set(declared):
                raise ConfigError(f"{plugin.key}: declares {sorted(t.__name__ for t in declared)} but makes "
                                  f"{sorted(t.__name__ for t in made)}")
            board._objects.update(made)
        order = {plugin.key: k for k, plugin in enumerate(plugins)}
        for plugin in plugins:
            # A process's parts (fracture's criterion) declare needs of their own, met at its place.
            for consumer in (plugin, *getattr(plugin, "parts", ())):
                for need in getattr(consumer, "needs", ()):
                    handed = board._check(plugin, need, order, simulation.schedules)
                    board._handed[(id(consumer), need.product)] = handed
                    if handed is not None:
                        board._users.setdefault(need.product, []).append(plugin.key)
        return board

    def _check(self, consumer, need: Need, order, schedules):
        name = need.product.__name__
        why = f" ({need.why})" if need.why else ""
        provider = self._providers.get(need.product)
        problem = None
        if provider is None:
            problem = f"needs {name}, which no process in the pipeline provides{why}"
        elif need.before and order[provider.key] > order[consumer.key]:
            problem = f"needs {name} from {provider.key}, which must come before it in pipeline{why}"
        elif need.every_step and not _every_step(schedules[provider.key]):
            problem = (f"needs {name} from {provider.key} on every step ({provider.key}.every: 1, "
                       f"got {schedules[provider.key]!r}){why}")
        if problem is None:
            return self._objects[need.product]
        if need.optional:
            return None
        remedy = getattr(consumer, "need_remedy", lambda product: "")(need.product)
        raise ConfigError(f"{consumer.key}: {problem}" + (f"; {remedy}" if remedy else ""))

    def get(self, consumer, product: type):
        """The ``product`` handed to ``consumer`` (``None`` for an unmet optional need)."""
        try:
            return self._handed[(id(consumer), product)]
        except KeyError:
            who = getattr(consumer, "key", type(consumer).__name__)
            raise ConfigError(f"{who}: asks for {product.__name__} without declaring it in needs") from None

    def objects(self) -> list:
        """Every product object on the board."""
        return list(self._objects.values())

    def provider_of(self, product: type):
        """The process providing ``product``, or ``None``."""
        return self._providers.get(product)

    def table(self) -> list[tuple[str, str, str]]:
        """``(product, provider, consumers)`` rows (``floesim -v``)."""
        return [(product.__name__, provider.key, ", ".join(self._users.get(product, ())) or "-")
                for product, provider in self._providers.items()]


def _every_step(schedule) -> bool:
    return isinstance(schedule, IterationInterval) and schedule.n == 1


def check_fields(plugins, state) -> None:
    """Every declared read field exists (core or declared by a plugin); every field has one writer."""
    writers = {}
    for plugin in plugins:
        for name in getattr(plugin, "writes", ()):
            if name in writers:
                raise ConfigError(f"{plugin.key}: writes floe field {name!r}, already written by {writers[name]}")
            writers[name] = plugin.key
    for plugin in plugins:
        for name in getattr(plugin, "reads", ()):
            if name not in state.fields and not hasattr(state, name):
                makers = ", ".join(sorted(writers)) or "none"
                raise ConfigError(f"{plugin.key}: reads floe field {name!r}, which no process in the pipeline "
                                  f"makes" + getattr(plugin, "field_remedy", lambda field: "")(name)
                                  + f" (fields written: {makers})")


# ------------------------------------------------------------------ product types
class Contacts:
    """The contacts of the latest force evaluation (made by the collision process).

    Updated in place by the provider's ``floesim_add_forces``; between two
    updates a consumer reads ``regions`` (a :class:`~floesim.geometry.overlap.Regions`
    of the overlap kernel; region coordinates are those of floe ``pair_i``),
    ``pair_i``, ``pair_j`` (rows; ``pair_j >= n`` is obstacle ``pair_j - n``
    of ``obstacles``), ``shift_x``, ``shift_y`` (m: the periodic image of
    ``pair_j`` in contact), and per region ``force`` and ``normal``.
    ``regions`` is ``None`` before the first force evaluation and after one
    with no floes.  ``obstacles`` (a :class:`~floesim.model.obstacles.Obstacles`) are
    the walls and coasts the provider's contacts see.
    """

    def __init__(self, obstacles):
        self.obstacles = obstacles
        self.clear()

    def clear(self) -> None:
        self.regions = None
        self.pair_i = self.pair_j = np.zeros(0, dtype=np.int64)
        self.shift_x = self.shift_y = np.zeros(0)
        self.force = np.zeros((0, 4))
        self.normal = np.zeros((0, 2))
        self.cell_size = None  # m, the provider's broad-phase cell size (a speed hint for other searches)

    def update(self, regions, pair_i, pair_j, shift_x, shift_y, force, normal) -> None:
        self.regions, self.pair_i, self.pair_j = regions, pair_i, pair_j
        self.shift_x, self.shift_y, self.force, self.normal = shift_x, shift_y, force, normal

    @property
    def any(self) -> bool:
        """Whether the latest force evaluation found at least one overlap region."""
        return self.regions is not None and self.regions.n_regions > 0


@dataclass(frozen=True)
class CellGrid:
    """The Eulerian cell layout (made by the grid process): ``nx × ny`` cells on the domain box."""

    nx: int
    ny: int


class AirTemperature:
    """Where the air freezes the ocean (made by the thermodynamics process).

    ``freezing(x, y, t)`` → bool array: the air temperature is below the
    ocean's at the points ``x, y`` (m) at time ``t`` (s).
    """

    def __init__(self, freezing):
        self.freezing = freezing


@dataclass(frozen=True)
class FloeSizeLimit:
    """The floe area (m²) below which floes are removed into sub-resolution ice (made by small_floes)."""

    min_area: float
