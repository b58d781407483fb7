#!/bin/bash
# GPU sweep C: the fill benchmark (thesis case, 1e6-particle 2D and 3D fills with M = 1e8,
# three sizes for linearity) and every stage of grfsim paper at thesis scale, both protocols.
set -x
nvidia-smi --query-gpu=name,memory.total --format=csv
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
timeout 200 python3 bench/fill.py --device cuda:0 --case thesis large2d large3d scaling --json $OUT/fill_cuda.json 2>&1 | grep -v "^Module\|^{" | head -20
timeout 330 python3 bench/paper.py --scale thesis --device cuda:0 --protocol both --json $OUT/paper_thesis_cuda.json 2>&1 | grep -v "^Module" | tail -45
