#!/bin/bash
# The measurements of bench/results/cells-dec24 (README "1-pixel points: sure cells, owners and
# blocks"), from the repository root with the old build at /tmp/old/build (git worktree of 0e0168f).
set -e
D=bench/results/cells-dec24 DATA=../shared/data/flights-3m.csv.gz
ROUNDS=3 $D/old-new.sh > $D/old-new.csv
for b in /tmp/old/build build; do
  $b/bench_native --data $DATA --plots scatter,splom --sizes 1920x1080 --owners private --split on --reps 9 \
    --out $D/split-$([ $b = build ] && echo new || echo old).json 2>/dev/null | grep split
done
.venv/bin/python bench/peers.py --serve build/bench_serve --data $DATA --scenes scatter,splom --rounds 5 --no-mpl --out $D/peers | tail -2
# bench_serve alone: 12 scatter images back to back, then 6 with 0.5 s idle before each.
(for i in $(seq 12); do echo "scatter 1"; done; for i in $(seq 6); do sleep 0.5; echo "scatter 1"; done; echo quit) |
  build/bench_serve --data $DATA --size 1920x1080 > $D/serve-warm-idle.txt
# the same with the build before (0e0168f):
.venv/bin/python bench/peers.py --serve /tmp/old/build/bench_serve --data $DATA --scenes scatter,splom --rounds 5 --no-mpl --out $D/peers-old | tail -2
