#!/bin/sh
# bench_view of the build before (6aeae9b, built in /tmp/old with this bench_view) and this one,
# alternating, two rounds; AMD EPYC VM, PoCL, 2 cores.
for r in 1 2; do for b in /tmp/old /work/main; do
  for c in "flights-100k.csv scatter distance,delay" "flights-100k.csv splom day,hour,delay,distance" \
           "flights-100k.csv pcp day,hour,delay,distance" \
           "flights-3m.csv.gz scatter distance,delay" "flights-3m.csv.gz splom day,hour,delay,distance"; do
    set -- $c
    echo "$(git -C $b rev-parse --short HEAD) round $r: $($b/build/bench_view --data data/$1 --plot $2 --columns $3 | sed 's/.*EPYC, //')"
  done
done; done
