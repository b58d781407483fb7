#!/bin/bash
# GPU sweep K: the fill with near lists (bit for bit against the CPU reference, the benchmark
# and its kernel profile, accept caps 16384 (default) / 8192 / 4096); the 2D and 3D step with
# the engine's defaults (count-then-fill lists on CUDA).
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 60 python3 bench/fill.py --device cuda:0 --case large2d large3d --profile --json $OUT/fill_cuda.json 2>&1 | f
timeout 40 python3 bench/fill.py --device cuda:0 --case large2d large3d --batch-accepts 8192 4096 --json $OUT/fill_caps.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --json $OUT/step2d.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --json $OUT/step3d.json 2>&1 | f
