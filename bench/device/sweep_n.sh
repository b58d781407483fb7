#!/bin/bash
# GPU sweep N (session 5, short calls: machines were taken back mid-call): part 1 the 3D step,
# part 2 the 2D step and the settled bodies.  See sweep_m.sh for what each line measures.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
if [ "$1" = 1 ]; then
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --lists both --profile --json $OUT/step3d_lists.json 2>&1 | f
timeout 120 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --erf-tails none zero --kernel-options '{}' '{"fast_math": true}' --json $OUT/step3d_erf_fast.json 2>&1 | f
else
timeout 70 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --erf-tails zero none --json $OUT/step2d.json 2>&1 | f
timeout 70 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --settle 3000 --json $OUT/step3d_settled.json 2>&1 | f
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
fi
