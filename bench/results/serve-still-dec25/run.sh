#!/bin/sh
# The build before (2c210db: the PNG still at once) and after (the still after 120 ms of rest; the
# point buckets compacted), alternating; /tmp/amortile-old and -new are those builds' binaries.
cd "$(dirname "$0")/../../.."
for round in 1 2; do
  for b in old new; do
    echo "== round $round, build $b"
    .venv/bin/python bench/serve_bench.py --amortile /tmp/amortile-$b --plots splom,scatter --sizes 1920x1080 \
      --levels 1,auto --clients 1 --steps 24 --anchor-views 0 --out /tmp/serve-$b-$round && cp /tmp/serve-$b-$round/serve_bench.json bench/results/serve-still-dec25/serve-$b-$round.json
  done
done
