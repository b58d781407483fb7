#!/bin/bash
# GPU sweep M (session 5): the fill's tail change and hard_conflict bit for bit against the CPU
# reference and timed; the 3D and 2D step with the erf cut at the D = 0 edge ('zero', the new
# CUDA default) against none, straight from the fill and after the fill's overlaps relaxed
# (--settle), with the 3D kernel profile; one-pass lists (now the CUDA default: an overflow
# refills into the full counts it took, no recount) against count + fill.  Then start the large paper run in the background.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 180 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --lists both --erf-tails zero none --profile --json $OUT/step3d.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --erf-tails zero none --json $OUT/step2d.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --settle 3000 --json $OUT/step3d_settled.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --settle 3000 --json $OUT/step2d_settled.json 2>&1 | f
