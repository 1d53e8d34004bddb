"""Zarr (v3) output store, written incrementally.

Layout (read it with ``xarray.open_datatree(path, engine="zarr")`` or
:func:`open_output`)::

    /            attrs: Conventions, floesim_version, config (resolved YAML), title
    /summary     dim time:   time, iteration, floe_count, record_start, total_mass,
                             momentum_x, momentum_y, angular_momentum, kinetic_energy,
                             exported_mass
    /grid        dims time, y, x: Eulerian fields of the grid plugin (if any)
    /lineage     dim link:   child, parent, time, process — one row per parent link of a
                             floe made by a process (see :func:`ancestors`); appended at
                             each flush with the links made since the previous record
    /floes       dim record: one row per living floe per output time:
                             time, floe_id, x, y, alpha, u, v, omega, h, area, mass,
                             inertia, rmax, node_count (+ plugin fields)
                 dim node:   node_x, node_y  (closed, counter-clockwise rings)
                 scalar:     geometry_container (CF-1.8 polygon geometry)

The records of output time ``k`` are rows ``record_start[k]`` to
``record_start[k] + floe_count[k]`` of ``/floes`` (a CF contiguous ragged
array; ``floe_count`` carries ``sample_dimension = "record"``).  Records are
buffered (at most ``output.buffer`` output times, and none longer than
``output.flush_seconds`` of wall time) and appended in one write per array;
``/summary`` is appended last, so a reader trusts rows up to the last summary
entry and :func:`open_output` trims anything a killed run left past it.

A restored run continues the store of its checkpoint: :meth:`OutputWriter.reopen`
cuts every array back to the checkpoint's position (what a run that went on
past the checkpoint wrote is dropped; nothing from before it is touched) and
appends from there.
"""

from __future__ import annotations

import json
import shutil
import time as wallclock
import warnings
from pathlib import Path

import numpy as np
import zarr

from floesim import __version__
from floesim.errors import ConfigError

FLOE_VARIABLES = {
    "time": ("s", "model time of the record"),
    "floe_id": ("1", "stable floe identifier"),
    "x": ("m", "centroid x"),
    "y": ("m", "centroid y"),
    "alpha": ("rad", "rotation angle"),
    "u": ("m s-1", "centroid velocity, x component"),
    "v": ("m s-1", "centroid velocity, y component"),
    "omega": ("rad s-1", "angular velocity, counter-clockwise"),
    "h": ("m", "floe thickness"),
    "area": ("m2", "floe area"),
    "mass": ("kg", "floe mass"),
    "inertia": ("kg m2", "moment of inertia about the centroid"),
    "rmax": ("m", "bounding radius"),
}
SUMMARY_VARIABLES = {
    "time": ("s", "model time"),
    "iteration": ("1", "completed steps"),
    "floe_count": ("1", "number of living floes"),
    "record_start": ("1", "first /floes record of this output time"),
    "total_mass": ("kg", "mass of all living floes"),
    "momentum_x": ("kg m s-1", "total linear momentum, x"),
    "momentum_y": ("kg m s-1", "total linear momentum, y"),
    "angular_momentum": ("kg m2 s-1", "spin + orbital angular momentum about the origin"),
    "kinetic_energy": ("J", "translational + rotational kinetic energy"),
    "exported_mass": ("kg", "cumulative mass that left through open sides"),
}
LINEAGE_VARIABLES = {
    "child": ("1", "id of the floe made by a process"),
    "parent": ("1", "id of one of its parent floes"),
    "time": ("s", "model time the child was made"),
    "process": ("1", "name of the process that made it"),
}
RECORD_CHUNK = 65_536
NODE_CHUNK = 262_144
TIME_CHUNK = 4_096


class OutputWriter:
    """Buffered writer of the floesim output store.

    :param path: store directory (``.zarr``)
    :param config_yaml: resolved config, stored as the root attribute ``config``
    :param buffer: output times held in memory between writes
    :param flush_seconds: wall-time bound (s) on how long a record stays in memory
        (so a killed run loses at most that much wall time of records); ``None``: no bound
    """

    def __init__(self, path, *, config_yaml: str = "", buffer: int = 10, overwrite: bool = False, attrs=None,
                 flush_seconds: float | None = None, _reopen: dict | None = None):
        self.path = Path(path)
        self.buffer_size = int(buffer)
        self.flush_seconds = flush_seconds
        self._pending: list[dict] = []
        self._pending_since = 0.0
        self._created = False  # this writer made the store at ``path`` (so discard() removes it)
        self._replaced = None  # the store that was at ``path``, moved aside until commit()
        if _reopen is not None:
            self._continue(_reopen, config_yaml, attrs)
            return
        if self.path.exists():
            if not overwrite:
                raise ConfigError(f"output.path: {self.path} exists; nothing was written (name another output.path, "
                                  f"or set output.overwrite=true to replace it)")
            self._replaced = self.path.with_name(self.path.name + ".replaced")
            if self._replaced.exists():
                shutil.rmtree(self._replaced)
            self.path.rename(self._replaced)
        self._created = True
        self.root = zarr.open_group(str(self.path), mode="w", zarr_format=3)
        self.root.attrs.update({
            "Conventions": "CF-1.8",
            "title": "floesim sea-ice floe simulation",
            "floesim_version": __version__,
            "config": config_yaml,
            **(attrs or {}),
        })
        self.floes = self.root.create_group("floes")
        self.summary = self.root.create_group("summary")
        self.floes.create_array("geometry_container", shape=(), dtype="i4", fill_value=0, attributes={
            "geometry_type": "polygon", "node_count": "node_count", "node_coordinates": "node_x node_y",
        })
        for name, (units, long_name) in SUMMARY_VARIABLES.items():
            dtype = "i8" if name in ("iteration", "floe_count", "record_start") else "f8"
            attrs = {"units": units, "long_name": long_name}
            if name == "floe_count":
                attrs["sample_dimension"] = "record"
            self.summary.create_array(name, shape=(0,), chunks=(TIME_CHUNK,), dtype=dtype,
                                      dimension_names=["time"], attributes=attrs)
        for name, (units, long_name) in FLOE_VARIABLES.items():
            dtype = "i8" if name == "floe_id" else "f8"
            self.floes.create_array(name, shape=(0,), chunks=(RECORD_CHUNK,), dtype=dtype,
                                    dimension_names=["record"], attributes={"units": units, "long_name": long_name})
        self.floes.create_array("node_count", shape=(0,), chunks=(RECORD_CHUNK,), dtype="i4",
                                dimension_names=["record"], attributes={"long_name": "nodes per polygon ring"})
        for name, axis in (("node_x", "X"), ("node_y", "Y")):
            self.floes.create_array(name, shape=(0,), chunks=(NODE_CHUNK,), dtype="f8", dimension_names=["node"],
                                    attributes={"units": "m", "axis": axis, "long_name": f"polygon vertex {axis.lower()}"})
        self._records_written = 0
        self._times_written = 0
        self._nodes_written = 0
        self._extra_attrs: dict[str, dict] = {}
        self._group_dims: dict[str, tuple] = {}

    def commit(self) -> None:
        """The run has started: delete the store this one replaced (``output.overwrite``)."""
        if self._replaced is not None:
            shutil.rmtree(self._replaced, ignore_errors=True)
            self._replaced = None

    def discard(self) -> None:
        """The run failed to start: remove the store this writer made (a new store or a restored
        run's copy) and put back the one it replaced; a store continued in place is left."""
        if self._created:
            shutil.rmtree(self.path, ignore_errors=True)
            self._created = False
        if self._replaced is not None:
            self._replaced.rename(self.path)
            self._replaced = None

    @property
    def times_taken(self) -> int:
        """Output times recorded so far, written or still buffered."""
        return self._times_written + len(self._pending)

    # ------------------------------------------------------ continuation
    def position(self) -> dict:
        """Where the store stands (after a flush): what a checkpoint keeps to continue it."""
        self.flush()
        return {"path": str(self.path.resolve()), "times": self._times_written, "records": self._records_written,
                "nodes": self._nodes_written, "links": getattr(self, "_lineage_seen", 0),
                "extra_attrs": dict(self._extra_attrs),
                "group_dims": dict(self._group_dims)}

    @classmethod
    def reopen(cls, position: dict, *, path=None, config_yaml: str = "", buffer: int = 10,
               flush_seconds: float | None = None, attrs=None) -> "OutputWriter":
        """Continue the store of a checkpoint's ``position`` (see :meth:`position`).

        ``path`` None continues the store in place; another path gets a copy of
        it, so the original is left as it was.  Either way every array is cut back
        to the checkpoint's position and the run appends from there.
        """
        source = Path(position["path"])
        target = source if path is None else Path(path)
        if not source.exists():
            raise ConfigError(f"output.path: the checkpoint's store {source} does not exist "
                                    f"(restore with output_path=<new store> to start a new one)")
        if target.resolve() != source.resolve():
            if target.exists():
                raise ConfigError(f"output.path: {target} exists; name a new store for the restored run")
            shutil.copytree(source, target)
        try:
            writer = cls(target, config_yaml=config_yaml, buffer=buffer, flush_seconds=flush_seconds, attrs=attrs,
                         _reopen=position)
        except BaseException:
            if target != source:
                shutil.rmtree(target, ignore_errors=True)
            raise
        writer._created = target.resolve() != source.resolve()
        return writer

    def _continue(self, position, config_yaml, attrs):
        _drop_consolidated_metadata(self.path)
        self.root = zarr.open_group(str(self.path), mode="r+", zarr_format=3, use_consolidated=False)
        trim_store(self.root, times=position["times"], records=position["records"], nodes=position["nodes"],
                   links=position.get("links", 0))
        self._lineage_seen = position.get("links", 0)
        self.root.attrs.update({"config": config_yaml, **(attrs or {})})
        self.floes = self.root["floes"]
        self.summary = self.root["summary"]
        self._records_written = position["records"]
        self._times_written = position["times"]
        self._nodes_written = position["nodes"]
        self._extra_attrs = dict(position["extra_attrs"])
        self._group_dims = dict(position["group_dims"])

    # ------------------------------------------------------------- write
    def record(self, state, clock, *, extra=None, summary=None) -> None:
        """Snapshot the state at the clock's time into the buffer (flushes when full).

        ``extra``: plugin fields (see ``floesim_diagnostics``); ``summary``:
        plugin scalars ``{name: (value, attrs)}`` for ``/summary``.
        """
        n = state.n
        px, py = state.world_vertices()
        counts = np.diff(state.offsets)
        # Close each ring: CF polygons repeat the first node.
        closed = np.insert(np.arange(px.size), state.offsets[1:], state.offsets[:-1]) if n else np.zeros(0, int)
        momentum = state.momentum()
        snap = {
            "floes": {
                "time": np.full(n, clock.time),
                "floe_id": state.id.copy(),
                **{name: state[name].copy() for name in FLOE_VARIABLES if name not in ("time", "floe_id")},
                "node_count": (counts + 1).astype(np.int32),
            },
            "nodes": {"node_x": px[closed], "node_y": py[closed]},
            "summary": {
                "time": clock.time, "iteration": clock.iteration, "floe_count": n,
                "total_mass": state.total_mass(), "momentum_x": momentum[0], "momentum_y": momentum[1],
                "angular_momentum": state.angular_momentum(), "kinetic_energy": state.kinetic_energy(),
                "exported_mass": state.exported_mass,
            },
        }
        snap["groups"] = {}
        snap["summary_extra"] = {}
        for name, (value, attrs) in (summary or {}).items():
            if name in SUMMARY_VARIABLES:
                raise ValueError(f"summary field {name!r} clashes with a core summary variable")
            snap["summary_extra"][name] = float(value)
            self._extra_attrs.setdefault(f"summary/{name}", dict(attrs))
        for name, (values, attrs) in (extra or {}).items():
            values = np.asarray(values)
            if "/" in name:
                # "group/field": a gridded field, one (…) array per output time.
                group, field = name.split("/", 1)
                snap["groups"].setdefault(group, {})[field] = values
                self._extra_attrs.setdefault(name, dict(attrs))
                continue
            if values.shape[0] != n:
                raise ValueError(f"output field {name!r}: expected {n} values, got {values.shape[0]}")
            snap["floes"][name] = values
            self._extra_attrs.setdefault(name, dict(attrs))
        snap["lineage"] = self._new_links(state.lineage)
        if not self._pending:
            self._pending_since = wallclock.monotonic()
        self._pending.append(snap)
        if len(self._pending) >= self.buffer_size:
            self.flush()
        else:
            self.flush_if_due()

    def flush_if_due(self) -> None:
        """Flush when the oldest buffered record is ``flush_seconds`` old (cheap: call it every step)."""
        if (self._pending and self.flush_seconds is not None
                and wallclock.monotonic() - self._pending_since >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        """Append all buffered output times to the store."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        for name in ("node_x", "node_y"):
            self.floes[name].append(np.concatenate([p["nodes"][name] for p in pending]))
        self._nodes_written += sum(p["nodes"]["node_x"].size for p in pending)
        names = pending[0]["floes"].keys()
        for name in names:
            data = np.concatenate([p["floes"][name] for p in pending])
            if name not in self.floes:
                self._create_extra(name, data)
            self.floes[name].append(data)
        for group in pending[0]["groups"]:
            self._append_group(group, pending)
        self._append_lineage(pending)
        starts = []
        for p in pending:
            starts.append(self._records_written)
            self._records_written += p["summary"]["floe_count"]
        # Plugin scalars before the core summary: a reader trusts what the core summary covers.
        extra_names = {name for p in pending for name in p["summary_extra"]}
        for name in sorted(extra_names):
            values = np.asarray([p["summary_extra"].get(name, np.nan) for p in pending])
            if name not in self.summary:
                self.summary.create_array(name, shape=(0,), chunks=(TIME_CHUNK,), dtype="f8",
                                          dimension_names=["time"],
                                          attributes=self._extra_attrs.get(f"summary/{name}", {}))
                if self._times_written:
                    self.summary[name].append(np.full(self._times_written, np.nan))
            self.summary[name].append(values)
        for name in self.summary.array_keys():
            if name not in SUMMARY_VARIABLES and name not in extra_names:
                self.summary[name].append(np.full(len(pending), np.nan))
        self._times_written += len(pending)
        for name in SUMMARY_VARIABLES:
            if name == "record_start":
                values = np.asarray(starts, dtype=np.int64)
            else:
                values = np.asarray([p["summary"][name] for p in pending])
            # Summary last: readers trust floes rows up to what the summary covers.
            self.summary[name].append(values.astype(self.summary[name].dtype))

    def write_coast(self, x, y, offsets) -> None:
        """Write the static coast/island polygons once, as group ``/coast``.

        ``x, y`` (m) are the open counter-clockwise rings of the polygons,
        ``offsets`` their start indices (``len = polygons + 1``).  The layout is
        that of ``/floes`` (CF-1.8 polygon geometry: ``node_count``, ``node_x``,
        ``node_y``, closed rings) on dims ``polygon`` and ``node``, so
        :func:`floe_polygons` decodes it.  No polygons: nothing is written.
        """
        offsets = np.asarray(offsets, dtype=np.int64)
        if offsets.size < 2:
            return
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        closed = np.insert(np.arange(x.size), offsets[1:], offsets[:-1])
        coast = self.root.create_group("coast", attributes={"long_name": "static coast and island polygons"})
        coast.create_array("geometry_container", shape=(), dtype="i4", fill_value=0, attributes={
            "geometry_type": "polygon", "node_count": "node_count", "node_coordinates": "node_x node_y",
        })
        arrays = {
            "node_count": (np.diff(offsets).astype(np.int32) + 1, "polygon", {"long_name": "nodes per polygon ring"}),
            "node_x": (x[closed], "node", {"units": "m", "axis": "X", "long_name": "polygon vertex x"}),
            "node_y": (y[closed], "node", {"units": "m", "axis": "Y", "long_name": "polygon vertex y"}),
        }
        for name, (values, dim, attrs) in arrays.items():
            arr = coast.create_array(name, shape=values.shape, dtype=values.dtype, dimension_names=[dim],
                                     attributes=attrs)
            arr[...] = values

    def set_group_coords(self, group: str, coords: dict) -> None:
        """Create group ``group`` with static coordinates ``{name: (values, attrs)}``,
        each on a dimension of its own name (e.g. cell centres ``x``, ``y``)."""
        g = self.root.require_group(group)
        for name, (values, attrs) in coords.items():
            values = np.asarray(values)
            if name in g:  # a continued store already has them
                continue
            arr = g.create_array(name, shape=values.shape, dtype=values.dtype, dimension_names=[name],
                                 attributes=dict(attrs))
            arr[...] = values
        self._group_dims[group] = tuple(coords)[::-1]  # (y, x) for coords given as x, y

    def _append_group(self, group, pending):
        g = self.root.require_group(group)
        if "time" not in g:
            g.create_array("time", shape=(0,), chunks=(TIME_CHUNK,), dtype="f8", dimension_names=["time"],
                           attributes={"units": "s", "long_name": "model time"})
        for field in pending[0]["groups"][group]:
            data = np.stack([p["groups"][group][field] for p in pending])
            if field not in g:
                dims = self._group_dims.get(group) or tuple(f"{field}_dim{k}" for k in range(1, data.ndim))
                g.create_array(field, shape=(0, *data.shape[1:]), chunks=(16, *data.shape[1:]), dtype=data.dtype,
                               dimension_names=["time", *dims], attributes=self._extra_attrs.get(f"{group}/{field}", {}))
            g[field].append(data)
        g["time"].append(np.asarray([p["summary"]["time"] for p in pending]))

    def _new_links(self, lineage):
        """Lineage links recorded since the previous snapshot, as arrays."""
        seen = getattr(self, "_lineage_seen", 0)
        self._lineage_seen = len(lineage)
        return {"child": np.asarray(lineage.child[seen:], dtype=np.int64),
                "parent": np.asarray(lineage.parent[seen:], dtype=np.int64),
                "time": np.asarray(lineage.time[seen:], dtype=np.float64),
                "process": np.asarray(lineage.process[seen:], dtype=str)}

    def _append_lineage(self, pending):
        links = [p["lineage"] for p in pending if "lineage" in p and p["lineage"]["child"].size]
        if not links:
            return
        if "lineage" not in self.root:
            g = self.root.create_group("lineage")
            for name, (units, long_name) in LINEAGE_VARIABLES.items():
                dtype = {"child": "i8", "parent": "i8", "time": "f8", "process": str}[name]
                g.create_array(name, shape=(0,), chunks=(RECORD_CHUNK,), dtype=dtype, dimension_names=["link"],
                               attributes={"units": units, "long_name": long_name})
        g = self.root["lineage"]
        for name in LINEAGE_VARIABLES:
            g[name].append(np.concatenate([p[name] for p in links]))

    def _create_extra(self, name, data):
        attrs = self._extra_attrs.get(name, {})
        shape = (0, *data.shape[1:])
        dims = ["record"] + [f"{name}_dim{k}" for k in range(1, data.ndim)]
        self.floes.create_array(name, shape=shape, chunks=(RECORD_CHUNK, *data.shape[1:]), dtype=data.dtype,
                                dimension_names=dims, attributes=attrs)
        if self._records_written:
            self.floes[name].append(np.full((self._records_written, *data.shape[1:]), np.nan, dtype=data.dtype))

    def set_attrs(self, **attrs) -> None:
        self.root.attrs.update({k: (v if isinstance(v, (str, int, float, bool)) else json.dumps(v))
                                for k, v in attrs.items()})

    def close(self) -> None:
        """Flush and consolidate the metadata (a store left unclosed stays readable)."""
        self.flush()
        with warnings.catch_warnings():
            # Consolidated metadata is a zarr-python extension of v3; xarray reads it.
            warnings.simplefilter("ignore", UserWarning)
            zarr.consolidate_metadata(str(self.path))


def open_output(path):
    """Open a floesim store as an :class:`xarray.DataTree`.

    Rows a killed run appended past the last complete summary entry are
    dropped, so a store is readable whatever moment the run stopped at.
    """
    import xarray as xr

    try:
        with warnings.catch_warnings():
            # A store of a run that never closed has no consolidated metadata.
            warnings.simplefilter("ignore", RuntimeWarning)
            tree = xr.open_datatree(str(path), engine="zarr", consolidated=None, chunks=None)
    except ValueError:
        # Killed mid-flush: arrays of one dimension differ in length.  Rebuild from zarr.
        tree = _open_partial(path)
    summary = tree["summary"].to_dataset()
    n_time = summary.sizes.get("time", 0)
    records = int(summary.record_start[-1] + summary.floe_count[-1]) if n_time else 0
    floes = tree["floes"].to_dataset()
    nodes = int(floes.node_count[:records].sum()) if records else 0
    tree["floes"] = xr.DataTree(floes.isel(record=slice(0, records), node=slice(0, nodes)))
    for name in tree.children:
        if name not in ("floes", "summary") and "time" in tree[name].dims:
            tree[name] = xr.DataTree(tree[name].to_dataset().isel(time=slice(0, n_time)))
    return tree


def _open_partial(path):
    """Every group of a store whose arrays a kill left at different lengths, each dimension
    cut to its shortest array (``/summary``, ``/floes``, ``/grid`` and any plugin group)."""
    import xarray as xr

    root = zarr.open_group(str(path), mode="r", use_consolidated=False)
    groups = {"/": xr.Dataset(attrs=dict(root.attrs))}
    for name, group in root.groups():
        arrays = dict(group.arrays())
        lengths = {}
        for arr in arrays.values():
            for dim, size in zip(arr.metadata.dimension_names or (), arr.shape):
                lengths[dim] = min(lengths.get(dim, size), size)
        variables = {}
        for key, arr in arrays.items():
            dims = tuple(arr.metadata.dimension_names or ())
            data = arr[tuple(slice(0, lengths[d]) for d in dims)] if dims else arr[()]
            variables[key] = xr.Variable(dims, data, attrs=dict(arr.attrs))
        groups[f"/{name}"] = xr.Dataset(variables, attrs=dict(group.attrs))
    return xr.DataTree.from_dict(groups)


def ancestors(tree, floe_id: int) -> list[int]:
    """All ancestors of floe ``floe_id`` in an output tree (``/lineage``), nearest first.

    Parents come before grandparents; a floe of the initial field (or one
    whose store has no ``/lineage`` group) has none.  Each ancestor appears
    once, even if it is reached through several merges.
    """
    if "lineage" not in tree.children:
        return []
    lin = tree["lineage"].to_dataset()
    child = np.asarray(lin.child)
    parent = np.asarray(lin.parent)
    found, frontier = [], [int(floe_id)]
    seen = {int(floe_id)}
    while frontier:
        nxt = []
        for p in parent[np.isin(child, frontier)].tolist():
            if p not in seen:
                seen.add(p)
                found.append(p)
                nxt.append(p)
        frontier = nxt
    return found
def trim_store(root, *, times: int, records: int, nodes: int, links: int = 0) -> None:
    """Cut every array of an open store back to ``times`` output times, ``records`` floe
    records with their ``nodes`` polygon nodes, and ``links`` lineage links.

    ``/coast`` is static (written once) and left as it is; every other group is cut
    along ``time``.
    """
    per_group = {"floes": {"record": records, "node": nodes}, "lineage": {"link": links}, "coast": {}}
    for name, group in root.groups():
        limits = per_group.get(name, {"time": times})
        for _, arr in group.arrays():
            dims = arr.metadata.dimension_names or ()
            shape = tuple(min(size, limits.get(dim, size)) for dim, size in zip(dims, arr.shape))
            if shape != arr.shape:
                arr.resize(shape)


def _drop_consolidated_metadata(path) -> None:
    """Remove the consolidated metadata of a closed store (stale once the store is appended to)."""
    meta = Path(path) / "zarr.json"
    doc = json.loads(meta.read_text())
    if doc.pop("consolidated_metadata", None) is not None:
        meta.write_text(json.dumps(doc, indent=2))


def floes_at(tree, index: int):
    """The ``/floes`` records of output time ``index`` as a Dataset (nodes included)."""
    summary = tree["summary"].to_dataset()
    floes = tree["floes"].to_dataset()
    start = int(summary.record_start[index])
    count = int(summary.floe_count[index])
    node_start = int(floes.node_count[:start].sum())
    node_stop = node_start + int(floes.node_count[start:start + count].sum())
    return floes.isel(record=slice(start, start + count), node=slice(node_start, node_stop))


def floe_polygons(floes, records=None):
    """Shapely polygons of a ``/floes`` Dataset whose nodes are those of its records: the whole
    ``/floes`` group or one output time from :func:`floes_at`.

    ``records``: indices (or a boolean mask) of the records wanted, from such a Dataset.  A
    Dataset of some records whose nodes were not selected with them (``ds.isel(record=...)``)
    cannot tell which nodes are whose: a ValueError says so, rather than returning other
    floes' rings.
    """
    import shapely

    counts = np.asarray(floes.node_count, dtype=np.int64)
    x = np.asarray(floes.node_x)
    y = np.asarray(floes.node_y)
    if counts.sum() != x.size:
        raise ValueError(f"floe_polygons: the {counts.size} records have {counts.sum()} nodes but the Dataset "
                         f"holds {x.size}: select records with floe_polygons(floes, records=...) on the whole "
                         f"/floes group, or take one output time with floesim.floes_at(tree, k)")
    ends = np.cumsum(counts)
    starts = ends - counts
    if records is not None:
        pick = np.arange(counts.size)[np.asarray(records)]
        starts, ends = starts[pick], ends[pick]
    return [shapely.Polygon(np.column_stack((x[s:e], y[s:e]))) for s, e in zip(starts, ends)]
