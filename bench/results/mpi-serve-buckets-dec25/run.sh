#!/bin/sh
# The build before (bd80dca: the other ranks draw every frame from the rows) and after (from buckets
# sorted as rank 0 sorts), alternating, one process and 2 ranks, levels 1 and 4; /tmp/amortile-old and
# -new are those builds' binaries.
cd "$(dirname "$0")/../../.."
for round in 1 2; do
  for level in 1 4; do
    for b in old new; do
      for n in 0 2; do
        .venv/bin/python bench/results/mpi-serve-buckets-dec25/pans.py /tmp/amortile-$b $n $level
      done
    done
  done
done
