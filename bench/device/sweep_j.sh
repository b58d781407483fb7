#!/bin/bash
# GPU sweep J: the fill's parallel path: fills against the CPU reference, bit for bit, then
# the fill benchmark with its kernel profile.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 60 python3 bench/fill.py --device cuda:0 --case large2d large3d --profile --json $OUT/fill_cuda.json 2>&1 | f
