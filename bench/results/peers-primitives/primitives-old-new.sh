#!/bin/bash
# Interleaved: base (d86ffd6) and new, 2 rounds.
cd /work/main
D1=data/flights-100k.csv; D3=data/flights-3m.csv.gz
for round in 1 2; do
for bin in /work/base/build/amortile build/amortile; do
  n=$([ $bin = build/amortile ] && echo new || echo old)
  for w in 0 1 2; do /tmp/t/time.sh $bin pcp100k-w$w-$n-r$round --data $D1 --plot pcp --columns day,hour,delay,distance --size 1920x1080 --line-width $w; done
  for ps in 1 2 3 5 8 16; do /tmp/t/time.sh $bin sc3m-s$ps-$n-r$round --data $D3 --plot scatter --x distance --y delay --size 1920x1080 --point-size $ps; done
done; done
