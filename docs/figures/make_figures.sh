#!/usr/bin/env bash
# Regenerate the images of docs/REPRODUCTION.md from the results of
#   python -m drillsweep run sweeps/paper.toml          (writes results/*.h5, about 10 min on 2 cores)
# Run from the repository root: bash docs/figures/make_figures.sh
set -euo pipefail
plot() { python -m drillsweep plot "$@" --overwrite; }
for f in 02 04 06 08; do plot results/fig$f.h5 --out docs/figures/fig$f.png --dpi 80; done
for f in 09 12 13 14; do plot results/fig$f.h5 --out docs/figures/fig$f.png --dpi 100; done
plot results/fig10.h5 --figure enlargement --xlim 2600:2900 --out docs/figures/fig10.png --dpi 100
plot results/fig11.h5 --out docs/figures/fig11.png --dpi 80
plot results/fig11_2690.h5 --out docs/figures/fig11_2690.png --dpi 80
plot results/fig15.h5 --out docs/figures/fig15.png --dpi 100
# The orbit diagram needs a classified sweep (not in sweeps/paper.toml; about 35 s on 2 cores).
[ -f results/orbit_length.h5 ] || python -m drillsweep length --wob 5000 --ldp 100:1500:20 \
    --t-end 1500 --transient 1400 --classify --jobs 2 --quiet --out results/orbit_length.h5
plot results/orbit_length.h5 --figure orbit --out docs/figures/orbit_length.png --dpi 100
