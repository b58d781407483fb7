#!/bin/bash
# GPU sweep H: the floors; the 2D step at 1.6e7 with hash-grid cells 1 and 0.5 of the reach;
# the 3D step at 8e6; the thesis-scale experiment with graphs; a 1e8 body.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
timeout 50 python3 bench/floors.py --device cuda:0 --step-json bench/data/device/s3/step2d.json --json $OUT/floors.json 2>&1 | f
timeout 40 python3 bench/fill.py --device cuda:0 --case large2d --profile --json $OUT/fill_profile.json 2>&1 | f
timeout 100 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --profile --json $OUT/step3d.json 2>&1 | f
timeout 25 python3 bench/floors.py --device cuda:0 --step-json $OUT/step3d.json 2>&1 | f | tail -2
timeout 170 python3 bench/scale.py --n 1e8 --device cuda:0 --cure-steps 100 --test-steps 100 --json $OUT/scale_1e8.json 2>&1 | f
timeout 80 python3 bench/paper.py --scale thesis --device cuda:0 --protocol both --json $OUT/paper_thesis_cuda.json 2>&1 | f | tail -8
