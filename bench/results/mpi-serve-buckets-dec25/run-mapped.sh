#!/bin/sh
# The buckets build (9dd41bc: each frame read into a vector, summed, written back) and the one that
# sums it in the mapped device buffer, alternating, 2 ranks; /tmp/amortile-buckets and -mapped are
# those builds' binaries.
cd "$(dirname "$0")/../../.."
for round in 1 2; do
  for b in buckets mapped; do
    .venv/bin/python bench/results/mpi-serve-buckets-dec25/pans.py /tmp/amortile-$b 2 1
  done
done
for b in buckets mapped; do
  .venv/bin/python bench/results/mpi-serve-buckets-dec25/pans.py /tmp/amortile-$b 2 4
done
