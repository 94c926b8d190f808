#!/bin/bash
# Amortized and native width-0 PCP frames of flights-100k, two builds interleaved round by round:
#   run.sh OLD_AMORTILE NEW_AMORTILE ROUNDS OUTDIR
# (the amortile render --log CSVs of every run go to OUTDIR; summary.py takes the medians)
OLD=$1; NEW=$2; R=$3; OUT=$4; D=$(dirname "$0")/../../../data/flights-100k.csv
mkdir -p "$OUT"
scenes=("3840x2160 1 isotropic" "3840x2160 2 isotropic" "3840x2160 4 isotropic" "3840x2160 4 vertical"
        "1920x1080 1 isotropic")
for r in $(seq "$R"); do
  for sc in "${scenes[@]}"; do
    read -r size a mode <<< "$sc"
    for b in old new; do
      bin=$OLD; [ $b = new ] && bin=$NEW
      frames=10; [ "$a" = 1 ] && frames=5
      "$bin" render --data "$D" --plot pcp --columns day,hour,delay,distance --size "$size" --line-width 0 \
        --amort "$a" --mode "$mode" --frames $frames --log "$OUT/$b-$size-$a-$mode-$r.csv" \
        --out "$OUT/$b-$size-$a-$mode.png" 2>/dev/null || echo "FAILED $b $sc"
    done
  done
done
