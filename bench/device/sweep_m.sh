#!/bin/bash
# GPU sweep M (session 5): the fill's tail change and hard_conflict bit for bit against the CPU
# reference; the 3D step: one-pass lists (now the CUDA default: an overflow refills into the
# full counts it took, no recount) against count + fill, with the kernel profile; the erf cut
# at the D = 0 edge ('zero') against none (the CUDA default) in 3D and 2D; Warp module
# options (fast math, 128-thread blocks, no grid-stride loop); and both steps after the fill's
# overlaps relaxed (--settle), as a body near rest rebuilds.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader
timeout 40 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --fills-only --json $OUT/cross_device_fills.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --lists both --profile --json $OUT/step3d_lists.json 2>&1 | f
timeout 120 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --erf-tails none zero --kernel-options '{}' '{"fast_math": true}' --json $OUT/step3d_erf_fast.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --kernel-options '{"block_dim": 128}' '{"default_grid_stride": false}' --json $OUT/step3d_opts.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --erf-tails zero none --json $OUT/step2d.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --settle 3000 --json $OUT/step3d_settled.json 2>&1 | f
timeout 90 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 --settle 3000 --json $OUT/step2d_settled.json 2>&1 | f
