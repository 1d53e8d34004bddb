"""Parallel kernels: a run's output does not depend on the thread count."""

import numba
import numpy as np
import pytest
import zarr

import floesim
from floesim.geometry import broad_phase
from floesim.geometry import polygons as geometry
from floesim.geometry import overlap
from floesim.geometry import rasterize
from floesim.geometry.broad_phase import _grid_geometry
from floesim.geometry.parallel import Launcher
from floesim.model.domain import Domain
from floesim.model.floe_field import voronoi_floes
from floesim.plugins.collision import kernels as collision_plugin
from floesim.plugins import drag, integrators


def packed_run(threads, path, n=700, steps=12):
    """A periodic box of ``n`` slightly overlapping Voronoi floes (contacts from the first step)
    plus a few concave ones, under gyres and wind, with the Eulerian grid."""
    side = float(np.sqrt(n / 0.9 * 4e6))
    cfg = floesim.compose([
        "floes.count=0", "domain.x0=0", f"domain.x1={side}", "domain.y0=0", f"domain.y1={side}",
        "domain.north.type=periodic", "domain.south.type=periodic", "domain.east.type=periodic",
        "domain.west.type=periodic", "ocean=gyres", "atmos=westerly", "run.dt=2", f"run.threads={threads}",
        "output.every=3", f"output.path={path}", "grid.nx=40", "grid.ny=40", "run.sort_every=5", "run.sort_min_floes=0",
    ])
    domain = Domain.from_config(floesim.engine.config.check_core(cfg).domain)
    rng = np.random.default_rng(3)
    cells = voronoi_floes(int(round(n / 0.9)), 1.0, domain, rng, relax=2)
    order = rng.permutation(len(cells))
    polys = []
    for k in order[:n]:
        c = cells[k].mean(axis=0)
        polys.append((cells[k] - c) * 1.005 + c)
    # A few of the left-out cells come back notched (one vertex pulled halfway to the
    # centre): concave floes, so the boundary-tracing and convex-piece paths run too.
    for k in order[n:n + 12]:
        c = cells[k].mean(axis=0)
        notched = (cells[k] - c) * 1.005 + c
        notched[0] = 0.5 * (notched[0] + c)
        polys.append(notched)
    state = floesim.FloeState(920.0)
    state.add(polys, 1.0)
    sim = floesim.Simulation(cfg, state=state)
    assert numba.get_num_threads() == threads
    sim.run(steps, progress=False)
    return sim


def store_arrays(path):
    out = {}
    root = zarr.open_group(str(path), mode="r")
    for name, array in root.arrays():
        out[name] = array[...]
    for gname, group in root.groups():
        for name, array in group.arrays():
            out[f"{gname}/{name}"] = array[...]
    return out


@pytest.mark.slow
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_one_and_two_threads_bit_identical(tmp_path):
    default = numba.get_num_threads()
    try:
        one = packed_run(1, tmp_path / "one.zarr")
        two = packed_run(2, tmp_path / "two.zarr")
    finally:
        numba.set_num_threads(default)
    # The scene is large enough for every parallel kernel to take its parallel path at 2 threads.
    numba.set_num_threads(2)
    try:
        state, d = one.state, one.domain
        collision = one.plugins[1]
        *_, ncx, ncy, _, _ = _grid_geometry(state.x, state.y, state.rmax, (d.x0, d.x1, d.y0, d.y1), True, True,
                                            collision._shapes.cell_size, None)
        assert broad_phase._SELF_PAIRS.n_chunks(ncx * ncy) > 0
        assert overlap._PAIR_ROWS.n_chunks(collision.contacts.pair_i.size) > 0
        assert drag._FIELD_DRAG.n_chunks(state.n) > 0
        assert integrators._VERLET.n_chunks(state.n) > 0
        assert rasterize._OVERLAPS.n_chunks(state.n) > 0
        assert geometry._TO_WORLD.n_chunks(state.n) > 0
        assert collision_plugin._REGION_FORCES.n_chunks(collision.contacts.regions.n_regions) > 0
        assert state.n >= collision_plugin._SUM_MIN_FLOES
    finally:
        numba.set_num_threads(default)
    assert collision.contacts.regions.n_regions > 1000
    a, b = store_arrays(tmp_path / "one.zarr"), store_arrays(tmp_path / "two.zarr")
    assert a.keys() == b.keys() and len(a) > 10
    for name in a:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert a[name].tobytes() == b[name].tobytes(), f"{name} differs between 1 and 2 threads"


def test_threads_setting_checked():
    with pytest.raises(floesim.ConfigError, match="run.threads"):
        floesim.Simulation(floesim.compose(["floes.count=3", "run.threads=0"]), output=False)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_uniform_drag_kernel_thread_independent():
    """The vectorized (reassociated) uniform-current drag sums: same bits in the serial and chunked kernels."""
    from floesim.plugins.drag import _surface_drag
    from floesim.model.forcing import _NO_GRID, UNIFORM

    rng = np.random.default_rng(0)
    n, m = 1000, 37
    qx, qy = rng.normal(size=n * m) * 500, rng.normal(size=n * m) * 500
    qw = rng.uniform(1e3, 1e4, n * m)
    qoff = np.arange(n + 1, dtype=np.int64) * m
    x, y, alpha = rng.normal(size=n), rng.normal(size=n), rng.uniform(0, 6, n)
    u, v, omega = rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1, rng.normal(size=n) * 1e-4
    default = numba.get_num_threads()
    out = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            f = [np.zeros(n), np.zeros(n), np.zeros(n)]
            _surface_drag(qx, qy, qw, qoff, x, y, alpha, u, v, omega, UNIFORM, np.array([0.1, -0.05]), _NO_GRID,
                          _NO_GRID, 3.081, 0.9, 0.43, False, UNIFORM, np.zeros(2), _NO_GRID, _NO_GRID, 1.2e-3, *f)
            out.append(np.concatenate(f))
    finally:
        numba.set_num_threads(default)
    assert out[0].tobytes() == out[1].tobytes()


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_contact_force_kernels_thread_independent():
    """Region forces in parallel chunks give the bits of the sequential loop, and the accumulation
    on two ranges of regions the same bits at 1 and 2 threads, equal to the sequential accumulation
    to round-off (a different association of the same sums)."""
    C = collision_plugin
    rng = np.random.default_rng(5)
    n, n_pairs = 3000, 9000
    pair_i = rng.integers(0, n, n_pairs)
    pair_j = rng.integers(0, n + 2, n_pairs)  # the last two: obstacles
    pair_j[pair_j == pair_i] = n
    pair_i, pair_j = pair_i.astype(np.int64), pair_j.astype(np.int64)
    shift_x = rng.choice([0.0, 1e4], n_pairs)
    shift_y = np.zeros(n_pairs)
    pair = np.sort(rng.integers(0, n_pairs, 12000)).astype(np.int64)
    nreg = pair.size
    area, chord = rng.uniform(1e2, 1e4, nreg), rng.uniform(10, 300, nreg)
    cx, cy = rng.normal(size=nreg) * 1e3, rng.normal(size=nreg) * 1e3
    gx, gy = rng.normal(size=n_pairs) * 100, rng.normal(size=n_pairs) * 100
    x, y = rng.normal(size=n) * 1e3, rng.normal(size=n) * 1e3
    u, v, omega = rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1, rng.normal(size=n) * 1e-4
    h, floe_area = rng.uniform(0.5, 2, n), rng.uniform(1e5, 1e6, n)
    mass, inertia = 920 * h * floe_area, 920 * h * floe_area ** 2 / 6
    default = numba.get_num_threads()
    results = []
    try:
        for threads, parallel in ((1, False), (1, True), (2, True)):
            numba.set_num_threads(threads)
            tangential = np.full(nreg, 0.01)  # spring displacements (m), updated in place
            region = [np.zeros((nreg, 4)), np.zeros((nreg, 2)), np.zeros(nreg), np.zeros((nreg, 2))]
            args = (pair, area, cx, cy, chord, gx, gy, pair_i, pair_j, shift_x, shift_y, n, x, y, u, v, omega, h,
                    np.sqrt(floe_area), 1.0 / mass, inertia, np.zeros(2), np.zeros(2), 5e7, 1.9e7, 0.25, 1.0, 1.0, 1, tangential, 0.3,
                    0.2, False, *region)  # damping 0.2: the dashpot too
            floe = [np.ones(n), np.ones(n), np.ones(n), np.ones((n, 2, 2))]
            if parallel:
                C._region_forces_chunks(-(-nreg // C._REGION_CHUNK), *args)
                C._accumulate_ranges(pair, cx, cy, pair_i, pair_j, shift_x, shift_y, n, x, y, h, floe_area,
                                     region[0], region[3], *floe)
            else:
                C._region_forces(0, nreg, *args)
                C._accumulate_forces(0, nreg, pair, cx, cy, pair_i, pair_j, shift_x, shift_y, n, x, y, h, floe_area,
                                     region[0], region[3], *floe)
            results.append(np.concatenate([a.ravel() for a in region + floe + [tangential]]))
    finally:
        numba.set_num_threads(default)
    assert np.isfinite(results[0]).all() and np.abs(results[0][-n:]).max() > 0
    assert results[1].tobytes() == results[2].tobytes()
    per_region = 4 * nreg + 2 * nreg + nreg + 2 * nreg
    assert results[0][:per_region].tobytes() == results[1][:per_region].tobytes()
    floe_sums = slice(per_region, per_region + 7 * n)
    np.testing.assert_allclose(results[1][floe_sums], results[0][floe_sums], rtol=1e-12,
                               atol=1e-12 * np.abs(results[0][floe_sums]).max())


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_chunked_grid_build_equals_sequential():
    """The broad-phase grid built by chunks of floes is the sequential one, array for array
    (each bucket in ascending floe order), and the candidate pairs come out the same."""
    rng = np.random.default_rng(11)
    n = 3000 + 17
    side = 1e5
    x, y = rng.uniform(0, side, n), rng.uniform(0, side, n)
    r = rng.uniform(200, 1500, n)
    r[:5] = 9000  # a few floes spanning many cells
    geo = _grid_geometry(x, y, r, (0, side, 0, side), True, True, None, None)
    x0, y0, lx, ly, ncx, ncy, ihx, ihy = geo
    spans = broad_phase._spans(x, y, r, x0, y0, ihx, ihy, ncx, ncy, True, True)
    default = numba.get_num_threads()
    try:
        serial = broad_phase._build_grid(x, y, r, *spans, ncx, ncy, lx, ly)
        pairs = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            for ranges in (broad_phase._GRID_RANGES, 7):
                chunked = broad_phase._build_grid_chunks(ranges, x, y, r, *spans, ncx, ncy, lx, ly)
                for a, b in zip(serial, chunked):
                    assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
            pairs.append(broad_phase.candidate_pairs(x, y, r, domain=(0, side, 0, side), periodic_x=True,
                                                     periodic_y=True))
    finally:
        numba.set_num_threads(default)
    for a, b in zip(*pairs):
        assert a.tobytes() == b.tobytes()
    assert pairs[0][0].size > n  # a dense enough scene for the test to mean something
    ref = broad_phase.brute_force_pairs(x, y, r, domain=(0, side, 0, side), periodic_x=True, periodic_y=True)
    got = broad_phase._sorted(*pairs[0])
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_per_pair_contact_kernels_thread_independent():
    """Pair normals (sums in region order), approach bound (a minimum), suspect-contact flags and
    the narrow phase's block packing: chunked kernels give the sequential bits."""
    C = collision_plugin
    rng = np.random.default_rng(8)
    n, n_pairs = 2000, 5 * C._PAIR_CHUNK + 3
    pair = np.sort(rng.integers(0, n_pairs, 7 * C._REGION_CHUNK)).astype(np.int64)
    pair[:3] = 0  # a pair with several regions at a chunk edge
    nreg = pair.size
    e = [rng.normal(size=nreg) * 1e3 for _ in range(4)]
    area = rng.uniform(1, 1e4, nreg)
    serial = [np.empty(n_pairs) for _ in range(3)]
    C._pair_normals(pair, n_pairs, *e, area, *serial)
    pair_i = rng.integers(0, n, n_pairs).astype(np.int64)
    pair_j = ((pair_i + 1 + rng.integers(0, n - 1, n_pairs)) % n).astype(np.int64)
    pair_j[-7:] = n  # obstacles
    shift = np.zeros(n_pairs)
    skip = rng.random(n_pairs) < 0.3
    floe = [rng.normal(size=n) * 1e4, rng.normal(size=n) * 1e4, rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1,
            rng.normal(size=n) * 1e-4, rng.uniform(500, 2000, n), rng.uniform(0.5, 2, n), rng.uniform(1e5, 4e6, n),
            rng.uniform(1e8, 4e9, n)]
    fp = pair_j < n  # the approach bound takes floe pairs only (as Collision._approach_bound passes them)
    bound = C._approach_bound_kernel(pair_i[fp], pair_j[fp], shift[fp], shift[fp], skip[fp], *floe, 5e7, 0.3)
    floe_area = rng.uniform(1e5, 4e6, n + 1)
    bad, deep = np.empty(nreg, np.bool_), np.empty(n_pairs, np.bool_)
    found = C._suspect_contacts(pair, area, pair_i, pair_j, n, floe_area, 0.001, *serial, bad, deep)
    default = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            chunked = [np.full(n_pairs, np.nan) for _ in range(3)]
            C._pair_normals_chunks(-(-n_pairs // C._PAIR_CHUNK), pair, n_pairs, *e, area, *chunked)
            for a, b in zip(serial, chunked):
                assert a.tobytes() == b.tobytes()
            m = int(fp.sum())
            assert C._approach_bound_chunks(-(-m // C._PAIR_CHUNK), pair_i[fp], pair_j[fp], shift[fp], shift[fp],
                                            skip[fp], *floe, 5e7, 0.3) == bound
            bad2, deep2 = np.empty(nreg, np.bool_), np.empty(n_pairs, np.bool_)
            assert C._suspect_contacts_chunks(7, pair, area, pair_i, pair_j, n, floe_area, 0.001, *serial, bad2,
                                              deep2) == found
            assert (bad2 == bad).all() and (deep2 == deep).all()
            rows = np.array([3, 0, 5, 2], np.int64)
            row0 = np.array([0, 4, 8, 14, 20], np.int64)
            outf = rng.normal(size=(20, 12))
            outi = rng.integers(0, 99, (20, 2)).astype(np.int64)
            keep = np.concatenate([np.arange(row0[c], row0[c] + rows[c]) for c in range(4)])
            first = np.concatenate(([0], np.cumsum(rows)))
            for cut in range(keep.size + 1):  # packed rows 0:cut and cut:end, cut at and inside blocks
                cols, pair2, npts = np.empty((12, keep.size)), np.empty(keep.size, np.int64), np.empty(keep.size,
                                                                                                     np.int64)
                overlap._columns_range(0, cut, first, row0, outf, outi, cols, pair2, npts)
                overlap._columns_range(cut, keep.size, first, row0, outf, outi, cols, pair2, npts)
                assert cols.tobytes() == np.ascontiguousarray(outf[keep].T).tobytes()
                assert pair2.tobytes() == outi[keep, 0].tobytes() and npts.tobytes() == outi[keep, 1].tobytes()
            # Blocks of thousands of rows (some empty): the packed copy in parallel chunks of rows.
            rows = rng.integers(0, 900, 12).astype(np.int64)
            rows[3] = 0
            row0 = np.concatenate(([0], np.cumsum(rows + 5)))
            outf = rng.normal(size=(row0[-1], 12))
            outi = rng.integers(0, 99, (row0[-1], 2)).astype(np.int64)
            keep = np.concatenate([np.arange(row0[c], row0[c] + rows[c]) for c in range(rows.size)])
            assert overlap._COLUMNS.n_chunks(keep.size) == (0 if threads == 1 else -(-keep.size // overlap._ROW_CHUNK))
            cols, pair2, npts = overlap._columns(outf, outi, row0, rows)
            assert cols.tobytes() == np.ascontiguousarray(outf[keep].T).tobytes()
            assert pair2.tobytes() == outi[keep, 0].tobytes() and npts.tobytes() == outi[keep, 1].tobytes()
    finally:
        numba.set_num_threads(default)
    assert found and bad.any() and 0 < bound[0] < np.inf and bound[1] >= 0  # (bound, the pair that sets it)


def test_carry_values_is_the_exact_join():
    """Spring history carried by key: each new row gets the value of the equal old row, else 0 —
    against a dictionary of the rows, for tables built serially and in parallel, at 1 and 2 threads."""
    from floesim.geometry.row_match import carry_values, match_rows

    rng = np.random.default_rng(2)
    default = numba.get_num_threads()
    try:
        for n_old, threads in ((3000, 1), (3000, 2), (200, 2)):
            numba.set_num_threads(threads)
            old = np.unique(rng.integers(-5, 40, (n_old, 3)), axis=0).astype(np.int64)
            values = rng.normal(size=old.shape[0])
            m = old.shape[0] // 2
            new = np.concatenate((old[rng.permutation(old.shape[0])[:m]], rng.integers(41, 60, (700, 3))))
            new = new[rng.permutation(new.shape[0])]
            where = {tuple(row): k for k, row in enumerate(old.tolist())}
            expect = np.array([values[where[t]] if t in where else 0.0 for t in map(tuple, new.tolist())])
            out = carry_values(new, old, values)
            a, b = match_rows(new, old)
            assert a.size == m and out.tobytes() == expect.tobytes()
            assert (old[b] == new[a]).all() and (np.diff(a) > 0).all()
            assert carry_values(new[:0], old, values).size == 0
            assert (carry_values(new, old[:0], values[:0]) == 0).all()
    finally:
        numba.set_num_threads(default)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_stable_step_passes_thread_independent():
    """The approach growth, the drag decay-rate maximum and the split of grown pairs by their
    actual circles give the serial kernels' bits in parallel chunks, at 1 and 2 threads."""
    C = collision_plugin
    rng = np.random.default_rng(8)
    n, n_pairs = 5000, 20000
    u, v, omega = rng.normal(size=n) * 0.3, rng.normal(size=n) * 0.3, rng.normal(size=n) * 1e-4
    rmax, h = rng.uniform(50, 5000, n), rng.uniform(0.3, 3, n)
    x, y = rng.uniform(0, 1e5, n), rng.uniform(0, 1e5, n)
    pair_i = rng.integers(0, n, n_pairs).astype(np.int64)
    pair_j = rng.integers(0, n, n_pairs).astype(np.int64)
    shift_x = rng.choice([0.0, 1e5, -1e5], n_pairs)
    shift_y = np.zeros(n_pairs)
    grown = rmax * 20  # about half the random pairs overlap
    travel = np.empty(n)
    C._rim_travel_range(0, n, u, v, omega, rmax, 2.5, travel)
    rate = drag._decay_rate_range(0, n, u, v, omega, rmax, h, 11.3, 920.0)
    split = C._split_serial(x, y, grown, pair_i, pair_j, shift_x, shift_y)
    assert 0.2 < split[0][0].size / n_pairs < 0.8
    default = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            out = np.full(n, np.nan)
            C._rim_travel_chunks(-(-n // C._FLOE_CHUNK), u, v, omega, rmax, 2.5, out)
            assert out.tobytes() == travel.tobytes()
            assert drag._decay_rate_chunks(-(-n // drag._BOUND_CHUNK), u, v, omega, rmax, h, 11.3, 920.0) == rate
            chunked = C._split_by_circles_chunks(-(-n_pairs // C._PAIR_CHUNK), x, y, grown, pair_i, pair_j, shift_x,
                                                 shift_y)
            for part, ref in zip(chunked, split):
                for a, b in zip(part, ref):
                    assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
        u[4321] = np.nan
        assert np.isnan(drag._decay_rate_chunks(-(-n // drag._BOUND_CHUNK), u, v, omega, rmax, h, 11.3, 920.0))
    finally:
        numba.set_num_threads(default)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_launcher_picks_serial_or_parallel():
    """The launcher runs the parallel driver from two threads and max(2 chunks, min_items) items, with
    ceil(n / chunk) chunks (or the fixed ranges), else the serial function over all items."""
    def serial_range(lo, hi, tag):
        return ("serial", lo, hi, tag)

    def serial(tag):
        return ("whole", tag)

    def parallel(n_chunks, tag):
        return ("parallel", n_chunks, tag)

    by_chunks = Launcher(serial_range=serial_range, parallel=parallel, chunk=10, min_items=50)
    two_chunks = Launcher(serial_range=serial_range, parallel=parallel, chunk=10)
    by_ranges = Launcher(serial=serial, parallel=parallel, ranges=4, min_items=100)
    default = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert by_chunks(10_000, "a") == ("serial", 0, 10_000, "a") and by_chunks.n_chunks(10_000) == 0
        assert by_ranges(10_000, "a") == ("whole", "a")
        numba.set_num_threads(2)
        assert by_chunks(49, "b") == ("serial", 0, 49, "b") and by_chunks.n_chunks(49) == 0
        assert by_chunks(50, "b") == ("parallel", 5, "b") == ("parallel", by_chunks.n_chunks(50), "b")
        assert by_chunks(51, "b") == ("parallel", 6, "b")
        assert two_chunks(19, "c") == ("serial", 0, 19, "c") and two_chunks(0, "c") == ("serial", 0, 0, "c")
        assert two_chunks(20, "c") == ("parallel", 2, "c")
        assert by_ranges(99, "d") == ("whole", "d")
        assert by_ranges(100, "d") == ("parallel", 4, "d") and by_ranges(10**6, "d") == ("parallel", 4, "d")
    finally:
        numba.set_num_threads(default)
    with pytest.raises(ValueError, match="serial"):
        Launcher(serial=serial, serial_range=serial_range, parallel=parallel, chunk=10)
    with pytest.raises(ValueError, match="chunk"):
        Launcher(serial=serial, parallel=parallel, chunk=10, ranges=4)


class _FakeClock:
    """Wall time that advances by the step time of the thread count set (s)."""

    def __init__(self, step_seconds):
        self.now, self.step_seconds, self.threads = 0.0, step_seconds, None

    def set_threads(self, n):
        self.threads = n

    def __call__(self):
        return self.now

    def step(self):
        self.now += self.step_seconds[self.threads]


def _drive(chooser, clock, steps):
    used = []
    for _ in range(steps):
        chooser.before_step()
        clock.step()
        used.append(clock.threads)
        chooser.after_step()
    return used


def test_thread_chooser_keeps_the_faster_count_and_follows_a_change_of_load():
    from floesim.engine import threads as mod

    clock = _FakeClock({1: 3.3e-3, 2: 2.4e-3})  # quiet: two threads faster
    chooser = mod.ThreadChooser(2, clock.set_threads, clock=clock)
    used = _drive(chooser, clock, 60)
    # FIRST_PROBE_AFTER steps at all threads, a warm-up at each count (untimed), then
    # PROBE_ROUNDS interleaved at each count, then the faster
    first = mod.FIRST_PROBE_AFTER
    probe = 2 + 2 * mod.PROBE_ROUNDS
    assert used[:first] == [2] * first
    assert used[first:first + probe] == [1, 2] + [1, 2] * mod.PROBE_ROUNDS
    assert set(used[first + probe:]) == {2} and chooser.current == 2
    clock.step_seconds = {1: 3.6e-3, 2: 8.9e-3}  # another process takes a core
    clock.now += mod.PROBE_SECONDS
    used = _drive(chooser, clock, mod.PROBE_EVERY + 20)
    assert chooser.current == 1 and used[-1] == 1 and chooser.probes == 2
    assert "threads auto (run.threads=null): 1 on" in chooser.report()
    # no probe again before PROBE_SECONDS have passed, however many steps; one step per call
    # of the driver (Simulation.run(1) in a loop) keeps the schedule
    before = chooser.probes
    clock.step_seconds = {1: 1e-6, 2: 1e-6}
    _drive(chooser, clock, 3 * mod.PROBE_EVERY)
    assert chooser.probes == before


def test_automatic_thread_count_changes_no_result():
    """run.threads=null switches counts between steps; the floes end bit-identical to one thread."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only")
    from floesim.engine import threads as mod

    runs = {}
    for threads in ("null", "1"):
        sim = floesim.Simulation(floesim.compose(["floes.count=60", f"run.threads={threads}"]), output=False)
        if sim.threads is not None:  # probe often, so that both counts run
            sim.threads._since = 0
            mod_every, mod_seconds = mod.PROBE_EVERY, mod.PROBE_SECONDS
            mod.PROBE_EVERY, mod.PROBE_SECONDS = 5, 0.0
        try:
            sim.run(40, progress=False)
        finally:
            if sim.threads is not None:
                mod.PROBE_EVERY, mod.PROBE_SECONDS = mod_every, mod_seconds
        runs[threads] = sim
    auto, one = runs["null"].state, runs["1"].state
    assert runs["null"].threads.probes >= 2
    for name in ("x", "y", "alpha", "u", "v", "omega"):
        assert np.array_equal(getattr(auto, name), getattr(one, name)), name
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
