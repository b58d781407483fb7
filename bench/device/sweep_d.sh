#!/bin/bash
# GPU sweep D: fill benchmark with the near-candidate pass; cross-device check against the
# current CPU reference; step benchmark on the GRF-like body (2D banded, 4e6).
set -x
nvidia-smi --query-gpu=name --format=csv,noheader
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
timeout 60 python3 bench/fill.py --device cuda:0 --case large2d large3d --json $OUT/fill_cuda.json 2>&1 | grep -v "^Module\|^{"

timeout 80 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --json $OUT/cross_device.json 2>&1 | grep -v "^Module" | tail -8
timeout 80 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 4000000 --body grf --json $OUT/step_cuda_grf.json 2>&1 | grep -v "^Module\|^{" | tail -3
