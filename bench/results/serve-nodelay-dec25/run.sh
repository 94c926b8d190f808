#!/bin/sh
# The build before (db2d1ac: Nagle's algorithm on) and after (TCP_NODELAY on each accepted socket),
# alternating; /tmp/amortile-old and -new are those builds' binaries.
cd "$(dirname "$0")/../../.."
for round in 1 2; do
  for b in old new; do
    echo "== round $round, build $b"
    .venv/bin/python bench/results/serve-nodelay-dec25/small_frames.py /tmp/amortile-$b
  done
done
