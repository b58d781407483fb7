#!/bin/bash
# GPU sweep E: the fill with the gathered-candidate scan; CPU/CUDA agreement; the 2D step at
# 1.6e7 with and without graphs and its kernel profile; the floors.
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
timeout 150 python3 bench/fill.py --device cuda:0 --case thesis large2d large3d scaling --json $OUT/fill_cuda.json 2>&1 | f
timeout 100 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --json $OUT/cross_device.json 2>&1 | f | tail -7
timeout 200 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --graphs both --profile --json $OUT/step2d.json 2>&1 | f
timeout 60 python3 bench/floors.py --device cuda:0 --step-json $OUT/step2d.json --json $OUT/floors.json 2>&1 | f
