#!/bin/bash
# GPU sweep F: the 3D step at 8e6; the thesis-scale experiment with graphs; a 1e8 body.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
timeout 150 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --profile --json $OUT/step3d.json 2>&1 | f
timeout 40 python3 bench/floors.py --device cuda:0 --step-json $OUT/step3d.json --json $OUT/floors3d.json 2>&1 | f | tail -2
timeout 130 python3 bench/paper.py --scale thesis --device cuda:0 --protocol both --json $OUT/paper_thesis_cuda.json 2>&1 | f | tail -8
timeout 260 python3 bench/scale.py --n 1e8 --device cuda:0 --cure-steps 100 --test-steps 100 --json $OUT/scale_1e8.json 2>&1 | f
