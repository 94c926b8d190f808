#!/bin/bash
# The measurements of bench/results/counts-dec24 (README "32-bit counts and the Python path"), from the
# repository root, with the build before (8472caf) at /tmp/old/build (git worktree, bench_native and
# bench_serve built) and this one at build.
set -e
D=bench/results/counts-dec24 DATA=../shared/data/flights-3m.csv.gz
for r in 1 2 3; do   # bench_native, old and new interleaved
  for b in /tmp/old/build build; do
    echo "$b $($b/bench_native --data $DATA --plots scatter,splom --sizes 1920x1080 --owners private --reps 11 \
      --out /tmp/bn.json 2>&1 | grep median | awk '{printf $6" "}')"
  done
done
for r in 1 2; do   # against Datashader, old and new one after the other
  for b in old new; do
    S=$([ $b = old ] && echo /tmp/old/build/bench_serve || echo build/bench_serve)
    .venv/bin/python bench/peers.py --serve $S --data $DATA --scenes scatter --rounds 5 --no-mpl --out /tmp/peers-$b-$r | tail -1
    mkdir -p $D/peers-$b-$r && cp /tmp/peers-$b-$r/peers.json $D/peers-$b-$r/
  done
done
PYTHONPATH=build/python .venv/bin/python bench/python_bench.py --data $DATA --scenes scatter,splom --rounds 7 --out $D/python.json
for t in float64 float32; do PYTHONPATH=build/python .venv/bin/python $D/python_calls.py $t $DATA; done
