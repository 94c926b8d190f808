#!/bin/sh
# bench_view (a served view's frame piece by piece), flights-3m, 1920x1080, panning 3 px every other
# frame, the build before (/work/old, 628037f) and this one alternating, two rounds.
for r in 1 2; do for cfg in "splom day,hour,delay,distance 1" "splom day,hour,delay,distance 4" "scatter distance,delay 1" "scatter distance,delay 4"; do
  set -- $cfg
  for b in old main; do echo -n "$b round $r: "; /work/$b/build/bench_view --plot $1 --columns $2 --level $3 --frames 40 2>&1 | grep device; done
done; done
