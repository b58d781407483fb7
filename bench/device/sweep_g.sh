#!/bin/bash
# GPU sweep G: grfsim paper at 100x the thesis's body (delta against size).
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
timeout 560 python3 bench/paper.py --scale 100 --device cuda:0 --protocol both --seeds ${SEEDS:-2} --json $OUT/paper_scale100_cuda.json 2>&1 | f | tail -12
