#!/usr/bin/env bash
# The README's pictures (docs/*.png): short runs of each scene, then floesim-plot.
#   bash scripts/make_docs_figures.sh [workdir]     (~12 min on 2 cores, most of it the nares run)
# then: python scripts/nares_fluxes.py WORKDIR/nares.zarr   (the README numbers)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-$(mktemp -d)}"
docs="$repo/docs"
mkdir -p "$docs"
cd "$work"
run() { floesim "$@" hydra.run.dir="$work/hydra" run.progress=false > /dev/null; }
run output.path=default.zarr floes.h_std=0.3
run scene=compression output.path=compression.zarr
run scene=shear_flow output.path=shear_flow.zarr
run scene=nares output.path=nares.zarr                         # 10 days (~10 min)
p="floesim-plot"
$p frame default.zarr -o "$docs/default.png" --dpi 50 --color h
$p frame compression.zarr -o "$docs/compression.png" --dpi 50 --color stress
$p frame shear_flow.zarr -o "$docs/shear_flow.png" --dpi 50 --color speed
$p frame nares.zarr -o "$docs/nares.png" --dpi 50 --title "Nares Strait" --color speed
$p fsd nares.zarr -o "$docs/fsd.png" --dpi 60 --title nares
$p itd default.zarr -o "$docs/itd.png" --dpi 60 --title "default, h_std = 0.3 m"
$p summary compression.zarr -o "$docs/summary.png" --dpi 60 --title compression
echo "pictures in $docs (runs in $work)"
