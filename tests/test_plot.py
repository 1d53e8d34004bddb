"""floesim-plot and floesim.analysis.plot: each picture renders to a non-empty image of the right size."""

import numpy as np
import pytest
from PIL import Image

import floesim
from floesim.analysis import plot_cli
from floesim.model.floe_field import write_geojson
from conftest import square


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A short periodic-x run with a coast, walls north/south, contacts and the grid."""
    tmp = tmp_path_factory.mktemp("plot")
    import shapely

    write_geojson(tmp / "coast.geojson", [shapely.box(20_000, -10_000, 30_000, 10_000)], 1.0)
    path = tmp / "run.zarr"
    cfg = floesim.compose(["floes.count=0", "run.steps=60", "run.dt=10", "output.every=10", f"output.path={path}",
                           "domain.east.type=periodic", "domain.west.type=periodic", "atmos=westerly",
                           f"coast.source={tmp / 'coast.geojson'}", "grid.nx=5", "grid.ny=5"])
    state = floesim.FloeState(920.0)
    rng = np.random.default_rng(1)
    # One floe across the east side (drawn twice), the others inside.
    gx, gy = np.meshgrid(np.arange(-40e3, 10e3, 8e3), np.arange(-40e3, 41e3, 8e3))
    sides = rng.uniform(1000, 6000, gx.size)
    polygons = [square(49_000.0, 0.0, 3000.0)] + [square(x, y, s) for x, y, s in zip(gx.ravel(), gy.ravel(), sides)]
    state.add(polygons, rng.uniform(0.5, 2.0, len(polygons)))
    floesim.Simulation(cfg, state=state).run()
    return path


def _size(path):
    assert path.stat().st_size > 1000
    with Image.open(path) as im:
        return im.size


@pytest.mark.parametrize("color", ["h", "speed", "stress"])
def test_frame_png(store, tmp_path, color):
    out = floesim.analysis.plot.frame(store, tmp_path / "f.png", color=color, time=-1, figsize=(6, 5), dpi=80)
    assert _size(out) == (480, 400)
    with Image.open(out) as im:
        assert len(np.unique(np.asarray(im.convert("RGB")).reshape(-1, 3), axis=0)) > 50


def test_frame_draws_periodic_copies_and_coast(store):
    tree = floesim.open_output(store)
    artist = floesim.analysis.plot._FrameArtist(tree)
    artist.draw(2)
    floes, coast = artist.ax.collections[0], artist.ax.collections[1]
    n = int(tree["summary"]["floe_count"][2])
    # The floe on the east side is drawn again across the west side.
    assert len(floes.get_paths()) == n + 1
    assert len(coast.get_paths()) == 1
    assert any(q.__class__.__name__ == "Quiver" for q in artist.ax.collections)


def test_cli_pictures(store, tmp_path, capsys):
    for command, size in (("frame", (800, 800)), ("fsd", (1100, 450)), ("itd", (1100, 450)), ("summary", (1100, 700))):
        out = tmp_path / f"{command}.png"
        assert plot_cli.main([command, str(store), "-o", str(out)]) == 0
        assert _size(out) == size, command
    assert "wrote" in capsys.readouterr().out
    # Floes inside a polygon (the western half of the box).
    out = tmp_path / "fsd_within.png"
    assert plot_cli.main(["fsd", str(store), "-o", str(out), "--within=-50000,-50000,0,-50000,0,50000,-50000,50000"]) == 0
    assert _size(out) == (1100, 450)


def test_cli_errors(tmp_path, store, capsys):
    assert plot_cli.main(["frame", str(tmp_path / "missing.zarr"), "-o", str(tmp_path / "x.png")]) == 2
    assert plot_cli.main(["frame", str(store), "-o", str(tmp_path / "x.png"), "--color", "nonsense"]) == 2
    assert plot_cli.main(["frame", str(store), "-o", str(tmp_path / "x.png"), "--time", "99"]) == 2
    assert "error" in capsys.readouterr().err


def test_animate_mp4_and_gif(store, tmp_path):
    mp4 = floesim.analysis.plot.animate(store, tmp_path / "run.mp4", figsize=(4, 4), dpi=80, progress=False)
    data = mp4.read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(frames)
    assert tuple(meta["size"]) == (320, 320)
    assert sum(1 for _ in frames) == 7
    gif = floesim.analysis.plot.animate(store, tmp_path / "run.gif", figsize=(4, 4), dpi=80, every=2, progress=False)
    with Image.open(gif) as im:
        assert im.size == (320, 320)
        assert im.n_frames == 4


def test_cli_takes_the_newest_of_several_stores_and_none(store, tmp_path, monkeypatch, capsys):
    """A shell glob that matches two runs draws the newer; no store: the newest below ./outputs."""
    import os
    import shutil

    older = tmp_path / "outputs" / "2026-01-01" / "00-00-00" / "floesim.zarr"
    newer = tmp_path / "outputs" / "2026-01-02" / "00-00-00" / "floesim.zarr"
    for path, stamp in ((older, 1.0e9), (newer, 2.0e9)):
        shutil.copytree(store, path)
        os.utime(path, (stamp, stamp))
    monkeypatch.chdir(tmp_path)
    assert plot_cli.main(["frame", str(older), str(newer), "-o", "two.png"]) == 0
    assert f"{newer} (the newest of 2)" in capsys.readouterr().out
    assert plot_cli.main(["frame", "-o", "none.png"]) == 0
    assert "(the newest of 2)" in capsys.readouterr().out


def test_cli_within_a_box_with_a_leading_minus(store, tmp_path):
    """--within x0,x1,y0,y1 (a box, floes.region's order) counts the same floes as the polygon."""
    from floesim import analysis

    tree = floesim.open_output(store)
    box = analysis.floe_sizes(tree, -1, within=[-50000, 0, -50000, 50000])
    polygon = analysis.floe_sizes(tree, -1, within=[(-50000, -50000), (0, -50000), (0, 50000), (-50000, 50000)])
    assert box.size > 0 and np.array_equal(np.sort(box), np.sort(polygon))
    assert box.size < analysis.floe_sizes(tree, -1).size
    out = tmp_path / "fsd.png"
    assert plot_cli.main(["fsd", str(store), "-o", str(out), "--within", "-50000,0,-50000,50000"]) == 0
    assert _size(out) == (1100, 450)
