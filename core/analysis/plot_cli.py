"""The ``floesim-plot`` command: pictures of a run's store (see :mod:`floesim.analysis.plot`).

    floesim-plot frame [STORE ...] -o frame.png --time -1 --color h
    floesim-plot animate [STORE ...] -o run.mp4 --color speed --every 2 --fps 12
    floesim-plot fsd [STORE ...] -o fsd.png [--within x0,x1,y0,y1 | --within x0,y0,x1,y1,x2,y2,...]
                     [--convention per_size|per_bin] [--per-decade 5] [--fit-min 1414]
    floesim-plot itd [STORE ...] -o itd.png
    floesim-plot stress [STORE ...] -o stress.png [--time N] [--within ...]
    floesim-plot summary [STORE ...] -o summary.png

No STORE: the newest run below ./outputs and ./multirun (Hydra's directories); several (a shell
glob such as ``outputs/*/*/floesim.zarr``): the newest of them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

WITHIN_HELP = ("count floes whose centroid is inside a box x0,x1,y0,y1 or a polygon x0,y0,x1,y1,x2,y2,... (m)")


def _within(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: numbers separated by commas") from None
    if len(values) == 4:
        if not (values[1] > values[0] and values[3] > values[2]):
            raise argparse.ArgumentTypeError("a box is x0,x1,y0,y1 (m) with x1 > x0 and y1 > y0")
        return values
    if len(values) < 6 or len(values) % 2:
        raise argparse.ArgumentTypeError("a box x0,x1,y0,y1 or a polygon x0,y0,x1,y1,x2,y2,... (m, >= 3 vertices)")
    return list(zip(values[::2], values[1::2]))


def newest_store(given) -> tuple[Path | None, str]:
    """The store to draw: the newest (by modification time) of ``given``, or of the runs below
    ./outputs and ./multirun when none is given; and a note saying which was chosen."""
    candidates = [Path(p) for p in given] if given else [
        *Path("outputs").glob("*/*/floesim.zarr"), *Path("multirun").glob("*/*/*/floesim.zarr")]
    if not candidates:
        return None, "no store given and none found below ./outputs or ./multirun"
    if len(candidates) == 1:
        return candidates[0], ""
    newest = max(candidates, key=lambda p: p.stat().st_mtime if p.exists() else -1.0)
    return newest, f"{newest} (the newest of {len(candidates)})"


def _join_within(argv):
    """``--within -1e4,...`` as ``--within=-1e4,...``: argparse would read a leading minus as an option."""
    out = list(argv)
    for k in range(len(out) - 1):
        if out[k] == "--within":
            out[k:k + 2] = [f"--within={out[k + 1]}"]
            break
    return out


def _size(text):
    try:
        w, h = (float(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError("size is WIDTHxHEIGHT in inches, e.g. 8x8") from None
    return (w, h)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="floesim-plot", description="Pictures of a floesim output store.")
    sub = p.add_subparsers(dest="command", required=True)

    def add(name, help_, default_out, size):
        s = sub.add_parser(name, help=help_)
        s.add_argument("store", nargs="*", help="the run's Zarr store (…/floesim.zarr); several: the newest; "
                                                 "none: the newest run below ./outputs or ./multirun")
        s.add_argument("-o", "--output", default=default_out, help=f"file to write (default {default_out})")
        s.add_argument("--dpi", type=int, default=100)
        s.add_argument("--size", type=_size, default=size,
                       help="figure size in inches, WxH" + ("" if size else " (default: from the domain's shape)"))
        s.add_argument("--title", default=None, help="text before the time stamp")
        return s

    from floesim.analysis.plot import COLOR_FIELDS

    colors = f"floe colour: {', '.join(COLOR_FIELDS)} or any /floes variable"
    s = add("frame", "floes at one output time (PNG)", "frame.png", None)
    s.add_argument("--time", type=int, default=-1, help="output index (-1: last)")
    s.add_argument("--color", default="h", help=colors)
    s.add_argument("--no-arrows", action="store_true", help="no /grid velocity arrows")
    s = add("animate", "every output time as MP4 (or GIF)", "run.mp4", None)
    s.add_argument("--color", default="h", help=colors)
    s.add_argument("--every", type=int, default=1, help="use every N-th output time")
    s.add_argument("--fps", type=int, default=10)
    s.add_argument("--no-arrows", action="store_true")
    s.add_argument("--no-progress", action="store_true")
    s = add("fsd", "floe size distribution on the paper's axes: floes per km2 per size bin against "
                   "L = sqrt(A), with its slope (PNG)", "fsd.png", (11.0, 4.5))
    s.add_argument("--time", type=int, default=-1, help="output index (-1: last)")
    s.add_argument("--within", type=_within, default=None, help=WITHIN_HELP)
    s.add_argument("--convention", choices=("per_size", "per_bin"), default="per_size",
                   help="per_size: divided by the bin width (slope 1 - 2 alpha, the paper's); "
                        "per_bin: floes per log bin (slope 2 - 2 alpha)")
    s.add_argument("--per-decade", type=int, default=5, help="log-spaced size bins per decade")
    s.add_argument("--fit-min", type=float, default=None,
                   help="smallest size L (m) in the slope fit (default: sqrt(small_floes.min_area))")
    s = add("itd", "ice thickness distribution with its gamma fit; mean, mode, std (PNG)", "itd.png", (11.0, 4.5))
    s.add_argument("--times", type=int, default=5, help="number of output times drawn")
    s.add_argument("--within", type=_within, default=None, help=WITHIN_HELP)
    s = add("stress", "floes' principal stresses against the Hibler yield curve (PNG)", "stress.png", (6.5, 6.0))
    s.add_argument("--time", type=int, default=None,
                   help="output index (default: the one followed by the most fractures)")
    s.add_argument("--within", type=_within, default=None, help=WITHIN_HELP)
    add("summary", "floe count, mass budget and energy through the run (PNG)", "summary.png", (11.0, 7.0))
    return p


def main(argv=None) -> int:
    """Console-script entry point; returns the exit code (2 for a bad store or argument)."""
    args = parser().parse_args(_join_within(sys.argv[1:] if argv is None else argv))
    from floesim.analysis import plot
    from floesim.io.output import open_output

    store, note = newest_store(args.store)
    if store is None:
        print(f"floesim-plot: error: {note}", file=sys.stderr)
        return 2
    if note:
        print(f"floesim-plot: {note}")
    try:
        tree = open_output(store)
    except (FileNotFoundError, KeyError, ValueError) as err:
        print(f"floesim-plot: error: {store}: not a floesim store ({err})", file=sys.stderr)
        return 2
    common = dict(dpi=args.dpi, figsize=args.size, title=args.title)
    try:
        if args.command == "frame":
            out = plot.frame(tree, args.output, time=args.time, color=args.color, arrows=not args.no_arrows, **common)
        elif args.command == "animate":
            out = plot.animate(tree, args.output, color=args.color, every=args.every, fps=args.fps,
                               arrows=not args.no_arrows, progress=not args.no_progress, **common)
        elif args.command == "fsd":
            out = plot.fsd(tree, args.output, time=args.time, within=args.within, convention=args.convention,
                           per_decade=args.per_decade, fit_min=args.fit_min, **common)
        elif args.command == "itd":
            out = plot.itd(tree, args.output, times=args.times, within=args.within, **common)
        elif args.command == "stress":
            out = plot.stress(tree, args.output, time=args.time, within=args.within, **common)
        else:
            out = plot.summary(tree, args.output, **common)
    except (KeyError, IndexError) as err:
        print(f"floesim-plot: error: {err.args[0] if err.args else err}", file=sys.stderr)
        return 2
    print(f"floesim-plot: wrote {out}")
    return 0


def entry() -> None:
    raise SystemExit(main())


if __name__ == "__main__":
    entry()
