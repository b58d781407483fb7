#!/bin/bash
# GPU sweep L (next session): the fill with the tail change (bit for bit against the CPU
# reference, the benchmark with its profile), the 3D step's kernel profile.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 60 python3 bench/fill.py --device cuda:0 --case large2d large3d scaling --profile --json $OUT/fill_cuda.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --profile --json $OUT/step3d.json 2>&1 | f
