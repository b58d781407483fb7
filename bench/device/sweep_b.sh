#!/bin/bash
# GPU sweep B: every stage of grfsim paper at thesis scale (both protocols), then the step benchmark.
set -x
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
timeout 330 python3 bench/paper.py --scale thesis --device cuda:0 --protocol both --json $OUT/paper_thesis_cuda.json 2>&1 | grep -v "^Module" | tail -40
timeout 200 python3 bench/step.py --device cuda:0 --dimension 2 3 --n 1000000 16000000 --json $OUT/step_cuda.json 2>&1 | grep -v "^Module" | tail -12
