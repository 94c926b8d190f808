#!/bin/bash
# `amortile render --amort 1 --frames 8 --log` of two builds interleaved (OLD, NEW), ROUNDS rounds:
# the median total_ms (render + what follows it in the amortizer) of frames 1-7 (frame 0 dropped).
OLD=${OLD:-/tmp/old/build/amortile} NEW=${NEW:-build/amortile} ROUNDS=${ROUNDS:-2} D=../shared/data
echo "round,build,scene,size,median_total_ms,median_render_ms"
med() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
for r in $(seq 1 $ROUNDS); do
  for scene in "scatter-100k|flights-100k.csv|--x distance --y delay" "scatter-3m|flights-3m.csv.gz|--x distance --y delay" \
               "splom-3m|flights-3m.csv.gz|--plot splom --columns day,hour,delay,distance" \
               "pcp-100k|flights-100k.csv|--plot pcp --columns day,hour,delay,distance"; do
    IFS='|' read -r name data args <<< "$scene"
    sizes="1920x1080"; [ $name = scatter-100k ] && sizes="480x270 1920x1080 3840x2160"
    for size in $sizes; do
      for b in old new; do
        bin=$OLD; [ $b = new ] && bin=$NEW
        $bin render --data $D/$data $args --size $size --margin 0 --amort 1 --frames 8 --log /tmp/cli-$b.csv --out /tmp/cli-$b.png --quiet
        t=$(tail -n +3 /tmp/cli-$b.csv | cut -d, -f8 | med); rn=$(tail -n +3 /tmp/cli-$b.csv | cut -d, -f6 | med)
        echo "$r,$b,$name,$size,$t,$rn"
      done
      cmp -s /tmp/cli-old.png /tmp/cli-new.png || echo "# $name $size: the PNGs differ"
    done
  done
done
