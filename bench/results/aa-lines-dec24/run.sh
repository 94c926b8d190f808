#!/bin/bash
# Anti-aliased PCP lines, the build before (d3442bf, in /tmp/old) and this one interleaved over two
# rounds: `amortile render --amort 1 --frames 6 --log`, median render_ms of frames 2-6, and
# `--amort 4 --frames 20`, median total_ms of the settled frames 17-20; the PNGs of both builds
# compared byte for byte. Then bench/peers.py (this build) against Datashader.
cd /work/main
OUT=bench/results/aa-lines-dec24
D=data/flights-100k.csv
echo "build,round,width,frame,render_ms" > $OUT/cli-old-new.csv
echo "build,round,width,frame,total_ms" > $OUT/cli-a4-old-new.csv
for round in 1 2; do
  for b in old new; do
    bin=$([ $b = old ] && echo /tmp/old/build/amortile || echo build/amortile)
    for w in 0 1 2; do
      $bin render --data $D --plot pcp --columns day,hour,delay,distance --size 1920x1080 --line-width $w \
        --amort 1 --frames 6 --log /tmp/aa-$b-$w.csv --out /tmp/aa-$b-$w.png > /dev/null 2>&1
      tail -n +2 /tmp/aa-$b-$w.csv | awk -F, -v b=$b -v r=$round -v w=$w '{print b "," r "," w "," $1 "," $6}' >> $OUT/cli-old-new.csv
    done
    for w in 1 2; do
      $bin render --data $D --plot pcp --columns day,hour,delay,distance --size 1920x1080 --line-width $w \
        --amort 4 --frames 20 --log /tmp/aa4-$b-$w.csv --out /tmp/aa4-$b-$w.png > /dev/null 2>&1
      tail -n +2 /tmp/aa4-$b-$w.csv | awk -F, -v b=$b -v r=$round -v w=$w '{print b "," r "," w "," $1 "," $8}' >> $OUT/cli-a4-old-new.csv
    done
  done
done
(for w in 0 1 2; do cmp /tmp/aa-old-$w.png /tmp/aa-new-$w.png && echo "native, width $w: the same PNG bytes"; done
 for w in 1 2; do cmp /tmp/aa4-old-$w.png /tmp/aa4-new-$w.png && echo "a = 4, width $w: the same PNG bytes"; done) > $OUT/png-compare.txt
/usr/bin/python3 - <<'PY' > $OUT/cli-old-new.txt
import csv, statistics, collections
t = collections.defaultdict(list)
for r in csv.DictReader(open("bench/results/aa-lines-dec24/cli-old-new.csv")):
    if int(r["frame"]) >= 1: t[(r["build"], r["width"], r["round"])].append(float(r["render_ms"]))
for w in "012":
    for rd in "12":
        o, n = statistics.median(t[("old", w, rd)]), statistics.median(t[("new", w, rd)])
        print(f"native, width {w} round {rd}: before {o:.1f} ms, now {n:.1f} ms, {o / n:.2f}x")
t = collections.defaultdict(list)
for r in csv.DictReader(open("bench/results/aa-lines-dec24/cli-a4-old-new.csv")):
    if int(r["frame"]) >= 16: t[(r["build"], r["width"], r["round"])].append(float(r["total_ms"]))
for w in "12":
    for rd in "12":
        o, n = statistics.median(t[("old", w, rd)]), statistics.median(t[("new", w, rd)])
        print(f"a = 4 settled, width {w} round {rd}: before {o:.1f} ms, now {n:.1f} ms, {o / n:.2f}x")
PY
.venv/bin/python bench/peers.py --serve build/bench_serve --data $D --rounds 3 --scenes pcp,pcp-aa --no-mpl --out $OUT/peers > $OUT/peers.log 2>&1
