#!/bin/bash
# Interleaved runs of bench_native from two builds (OLD, NEW), 1-pixel scatter and SPLOM of flights-3m
# at 1920x1080: ROUNDS rounds, each build's median of 7 repetitions per round.
OLD=${OLD:-/tmp/old/build/bench_native} NEW=${NEW:-build/bench_native} ROUNDS=${ROUNDS:-3}
DATA=${DATA:-../shared/data/flights-3m.csv.gz} OUT=${OUT:-bench/results/cells-dec24}
echo "round,build,plot,median_ms"
for r in $(seq 1 $ROUNDS); do
  for b in old new; do
    bin=$OLD; [ $b = new ] && bin=$NEW
    $bin --data $DATA --plots scatter,splom --sizes 1920x1080 --owners private --reps 7 --out /tmp/oldnew-$b.json 2>/dev/null |
      awk -v r=$r -v b=$b '/median/ {split($1, p, "/"); print r "," b "," p[1] "," $6}'
  done
done
