#!/bin/bash
# Canvas.points and the module's aggregate, the Python module of the build before (8472caf, at
# /tmp/old/build/python) and of this one, alternating processes, float64 and float32 DataFrames.
DATA=${1:-../shared/data/flights-3m.csv.gz}
for r in 1 2; do
  for t in float64 float32; do
    for b in /tmp/old/build build; do
      echo "$([ $b = build ] && echo new || echo old) $(PYTHONPATH=$b/python .venv/bin/python bench/results/counts-dec24/python_calls.py $t $DATA | grep aggregate)"
    done
  done
done
