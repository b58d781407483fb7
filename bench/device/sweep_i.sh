#!/bin/bash
# GPU sweep I (what device time allowed of H): the floors (copy bandwidth, FMA peak, pair
# rates in 2D and 3D); the fill's kernel profile; the 3D step at 8e6; a 1e8 body.
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-unknown}
f() { grep -v "^Module\|^{\|^Warp"; }
timeout 45 python3 bench/floors.py --device cuda:0 --step-json bench/data/device/s3/step2d.json --json $OUT/floors.json 2>&1 | f
timeout 40 python3 bench/fill.py --device cuda:0 --case large2d --profile --json $OUT/fill_profile.json 2>&1 | f
timeout 100 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 --profile --json $OUT/step3d.json 2>&1 | f
timeout 150 python3 bench/scale.py --n 1e8 --device cuda:0 --cure-steps 100 --test-steps 100 --json $OUT/scale_1e8.json 2>&1 | f
