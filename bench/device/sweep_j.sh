#!/bin/bash
# GPU sweep J: the fill's parallel path (fills against the CPU reference bit for bit, the fill
# benchmark and its profile); one-pass rebuilds against count-then-fill in 2D and 3D; floors, same card.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 60 python3 bench/fill.py --device cuda:0 --case large2d large3d --profile --json $OUT/fill_cuda.json 2>&1 | f
timeout 150 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --lists both --profile --json $OUT/step2d_lists.json 2>&1 | f
timeout 100 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --lists both --json $OUT/step3d_lists.json 2>&1 | f
timeout 60 python3 bench/floors.py --device cuda:0 --step-json $OUT/step2d_lists.json $OUT/step3d_lists.json --json $OUT/floors.json 2>&1 | f
