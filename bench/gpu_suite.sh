#!/usr/bin/env bash
# grfsim's GPU measurements, one named part per device call (each ends well inside 10
# minutes).  Run from the project root on a machine with a GPU and Warp importable; figures
# land in $OUT (default out/gpu) as JSON, with the card and $GRFSIM_COMMIT in each.
#
#   bash bench/gpu_suite.sh PART [PART ...]
#
# Parts:
#   check    the CUDA results against the CPU's: fills bit for bit, steps and a job's curves
#            (bench/cross_device.py against bench/data/cross_device_cpu.npz)
#   fill     the 1e6-particle GRF fills, 2D and 3D, M = 1e8 (bench/fill.py)
#   step     the RK2 step: 2D at N = 1.6e7 and 3D at N = 8e6, straight from the fill and
#            settled (bench/step.py)
#   paper    grfsim paper at the thesis's scale, both protocols (bench/paper.py)
#   floors   the device's memory and compute floors of a step (bench/floors.py)
set -uo pipefail
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo unknown)}
quiet() { grep -v "^Module\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null

part() {
  case "$1" in
    check)
      timeout 120 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz \
        --json "$OUT/cross_device.json" 2>&1 | quiet ;;
    fill)
      timeout 120 python3 bench/fill.py --device cuda:0 --case large2d large3d --json "$OUT/fill_cuda.json" 2>&1 | quiet ;;
    step)
      timeout 150 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 \
        --json "$OUT/step2d.json" 2>&1 | quiet
      timeout 150 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 \
        --json "$OUT/step3d.json" 2>&1 | quiet
      timeout 150 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --settle 3000 \
        --json "$OUT/step2d_settled.json" 2>&1 | quiet ;;
    paper)
      timeout 300 python3 bench/paper.py --scale thesis --device cuda:0 --protocol both --seeds 3 \
        --out "$OUT/paper_thesis" --json "$OUT/paper_thesis_cuda.json" 2>&1 | quiet ;;
    floors)
      timeout 120 python3 bench/floors.py --device cuda:0 --json "$OUT/floors.json" 2>&1 | quiet ;;
    *)
      echo "unknown part: $1 (see the head of this script)"; return 2 ;;
  esac
}

[ $# -gt 0 ] || { sed -n '2,18p' "$0"; exit 2; }
for p in "$@"; do
  echo "== $p"
  part "$p"
done
