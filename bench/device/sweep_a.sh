#!/bin/bash
# GPU sweep A: CPU/CUDA agreement (against the stored CPU reference) and the fill benchmark.
# Run on the device machine with PYTHONPATH set (see DEVELOPERS notes in bench/RESULTS.md).
set -x
nvidia-smi --query-gpu=name,memory.total --format=csv
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
timeout 200 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz --json $OUT/cross_device.json 2>&1 | grep -v "^Module"
timeout 280 python3 bench/fill.py --device cuda:0 --case thesis large2d large3d scaling --json $OUT/fill_cuda.json 2>&1 | grep -v "^Module" | head -20
