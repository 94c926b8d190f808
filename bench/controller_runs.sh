#!/usr/bin/env bash
# Real runs of the adaptive level: flights-3m PCP at 1920x1080 through both controllers for each
# target frame rate, one log per run, then the chart (bench/tools/plot_controller.py).
#   bench/controller_runs.sh [BUILD_DIR] [OUT_DIR] [FRAMES] [TARGETS...]
set -euo pipefail
build=${1:-build}
out=${2:-bench/results/controller}
frames=${3:-100}
shift $(( $# > 3 ? 3 : $# )) || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(2 5 10)
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
for fps in "${targets[@]}"; do
  for ctl in model paper; do
    "$build/amortile" render --data "$here/data/flights-3m.csv.gz" --plot pcp --columns day,hour,delay,distance \
      --size 1920x1080 --margin 0 --amort auto --target-fps "$fps" --controller "$ctl" --max-level 16 \
      --frames "$frames" --log "$out/pcp-$ctl-${fps}fps.csv" --quiet
    echo "done: $ctl at $fps fps"
  done
done
/usr/bin/python3 "$here/bench/tools/plot_controller.py" "$out" "$out/controllers.png"
