#!/bin/bash
# GPU sweep D: fill benchmark after the early-break change; step benchmark on the GRF-like
# body (2D banded and hookean at 1e6 and 1.6e7); cross-device check against the new CPU reference.
set -x
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
timeout 120 python3 bench/fill.py --device cuda:0 --case large2d large3d scaling --json $OUT/fill_cuda.json 2>&1 | grep -v "^Module\|^{" | head -12
timeout 240 python3 bench/step.py --device cuda:0 --dimension 2 --n 1000000 16000000 --body grf --json $OUT/step_cuda_grf.json 2>&1 | grep -v "^Module\|^{" | tail -6
timeout 120 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --json $OUT/cross_device.json 2>&1 | grep -v "^Module" | tail -8
