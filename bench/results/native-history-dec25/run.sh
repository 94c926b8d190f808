#!/bin/sh
# bench_view at level 1 (flights-3m, 1920x1080, panning 3 px every other frame): the build before
# (copying a native frame into the history; /tmp/bench_view_old) and this one (the frame's U becomes
# the history), alternating, two rounds.
cd "$(dirname "$0")/../../.."
for r in 1 2; do for cfg in "splom day,hour,delay,distance" "scatter distance,delay" "pcp day,hour,delay,distance"; do
  set -- $cfg
  for b in /tmp/bench_view_old build/bench_view; do echo "$b round $r: $($b --plot $1 --columns $2 --level 1 --frames 40 2>&1 | grep -v '^#' | tail -2 | tr '\n' ' ')"; done
done; done
