#!/bin/sh
# amortile serve end to end (bench/serve_bench.py, one client, a = 4, auto encoding), the build before
# (/tmp/old, 6aeae9b) and this one alternating, two rounds.
for r in 1 2; do for b in /tmp/old /work/main; do
  for d in flights-100k.csv flights-3m.csv.gz; do
    echo "$(git -C $b rev-parse --short HEAD) round $r $d: $(.venv/bin/python bench/serve_bench.py --amortile $b/build/amortile \
      --data data/$d --plots splom,pcp --sizes 1920x1080 --levels 4 --clients 1 --anchor-views 0 --out /tmp/sb-$r-$(basename $b) 2>&1 | grep fps | tr '\n' ' ')"
  done
done; done
