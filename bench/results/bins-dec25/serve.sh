#!/bin/sh
# amortile serve end to end (bench/serve_bench.py, one client, auto encoding), the build before
# (/work/old, 628037f) and this one alternating, two rounds, at levels 1, 4 and auto (target 10 frames/s).
for r in 1 2; do for b in /work/old /work/main; do
  for p in splom; do
    echo "$(git -C $b rev-parse --short HEAD) round $r $p: $(.venv/bin/python bench/serve_bench.py --amortile $b/build/amortile \
      --data data/flights-3m.csv.gz --plots $p --sizes 1920x1080 --levels 1,4,auto --clients 1 --anchor-views 0 --out /tmp/sb-$r-$(basename $b) 2>&1 | grep fps | tr '\n' ' ')"
  done
done; done
