#!/usr/bin/env bash
# The README's pictures (docs/*.png): short runs of each scene, then floesim-plot.
#   bash scripts/make_docs_figures.sh [workdir]     (about an hour on 2 cores: nares 10 days, winter 2 days)
# then (the README's reproduction table):
#   python scripts/nares_fluxes.py WORKDIR/nares.zarr
#   python scripts/experiment_numbers.py winter WORKDIR/winter.zarr
#   floesim scene=compression -m collision.E=5e7,1e8,1.5e8 hydra.sweep.dir=WORKDIR/compression
#   python scripts/experiment_numbers.py compression WORKDIR/compression
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-$(mktemp -d)}"
docs="$repo/docs"
mkdir -p "$docs"
cd "$work"
run() { floesim "$@" hydra.run.dir="$work/hydra" run.progress=false output.overwrite=true > /dev/null; }
run output.path=default.zarr floes.h_std=0.3
run scene=compression output.path=compression.zarr collision.E=1.5e8
run scene=winter output.path=winter.zarr run.steps=17280                     # 2 of the 35 days
run scene=shear_flow output.path=shear_flow.zarr
run scene=nares output.path=nares.zarr                         # 10 days
p="floesim-plot"
$p frame default.zarr -o "$docs/default.png" --dpi 50 --color h
$p frame compression.zarr -o "$docs/compression.png" --dpi 50 --color stress
$p frame shear_flow.zarr -o "$docs/shear_flow.png" --dpi 50 --color speed
$p frame nares.zarr -o "$docs/nares.png" --dpi 50 --title "Nares Strait" --color speed
$p frame winter.zarr -o "$docs/winter.png" --dpi 50 --title winter --color h
$p itd winter.zarr -o "$docs/winter_itd.png" --dpi 60 --title winter
$p fsd nares.zarr -o "$docs/fsd.png" --dpi 60 --title nares
$p itd default.zarr -o "$docs/itd.png" --dpi 60 --title "default, h_std = 0.3 m"
$p summary compression.zarr -o "$docs/summary.png" --dpi 60 --title compression
echo "pictures in $docs (runs in $work)"
