#!/usr/bin/env bash
# grfsim's GPU measurements, one named part per step of a device call (each part ends well
# inside 10 minutes).  Run from the project root on a machine with a GPU and Warp importable.
# Each part writes into $WORK/<part>/ and, once it ends, packs that folder into
# $OUT/<part>.tgz (so a call cut short keeps the parts it finished).
#
#   GRFSIM_COMMIT=<commit> bash bench/gpu_suite.sh PART [PART ...]
#
# Parts:
#   check     the CUDA results against the CPU's: fills bit for bit, steps and a job's curves
#             (bench/cross_device.py against bench/data/cross_device_cpu.npz)
#   fill      the 1e6-particle GRF fills, 2D and 3D, M = 1e8 (bench/fill.py)
#   step      the step: 2D at N = 1.6e7 (RK2 and velocity Verlet, each pair once and from both
#             sides) and 3D at N = 8e6 (RK2, velocity Verlet)
#   paper     grfsim paper at the thesis's scale, both protocols, 3 seeds (bench/paper.py): the
#             bodies together (the CUDA default: one simulation per stage), then, warm, together
#             again and one body after another (--no-together)
#   paper10   the same at scale 10, together only
#   paper4    the bodies in 4 processes sharing the GPU (--jobs 4 --no-together)
#   lanes     a small body's step, two-sided sums against each pair once with its pair pass over
#             1 to 8 threads a particle (bench/step.py --pair-lanes), 1e4 to 2e5 particles, RK2
#   paperonce the thesis experiment (bodies together) with two-sided sums and with each pair
#             once (bench/paper.py --pair-once-below), each cold then warm
#   paper10once scale 10 the same two ways
#   fastmath  float32 with fast math: bench/accuracy.py's errors beside plain float32's, and scale
#             10 with it (bench/paper.py --kernel-options), cold then warm
#   fastmath2 the fastmath part's accuracy run, then scale 10 without fast math, cold then warm
#             (run at once after fastmath, on the same machine: one comparison)
#   warmcold  on a fresh machine, `grfsim warmup`, then the thesis experiment and scale 10 as the
#             first runs after it (bodies together)
#   stepopts  a cured body's RK2 step, erf_tails all / none by fast_math off / on, 2.4e4 and 2.4e5
#   stepprof  a cured body's RK2 step kernel by kernel (CUDA timing), 2.4e4 and 2.4e5 particles,
#             two-sided and each pair once (bench/step.py --cured --profile)
#   linear    the linear response's cost against size to 1e6 (bench/linear.py), Warp's CG in
#             float64 and in float32 refined in float64
#   delta1    the size study's bodies (bench/isotropy_size.py, one record per body) at the
#             thesis's size: CP and 5 GRF seeds, the linear stage and both protocols
#   delta10   at 10x: CP and 5 GRF seeds, both protocols
#   delta100  at 100x: CP and 3 GRF seeds, the linear stage only (--protocol none)
#   delta1000 at 1000x: CP and 1 GRF seed, the linear stage only
#   delta1000cp, delta1000grf: one body of delta1000 each (a call apiece: ~8 minutes);
#             SEEDS=1 bash bench/gpu_suite.sh delta1000grf takes another GRF seed
#   delta100cp at 100x, CP alone
#   qs100     at 100x: CP and 3 GRF seeds, the linear stage and the quasi-static protocol
#             (~3 minutes a body: run it twice with WORK kept, the second call resumes)
#   seam      the periodic cell's cost in a step (bench/step.py --seam), 2D and 3D
#   floors    the device's memory and compute floors of a step (bench/floors.py)
#   firecheck the device FIRE against a host loop of its rules, plain and from graphs
#             (bench/fire_check.py)
#   cure100   the cure at 100x the thesis's body (~4.6e5 particles) to force balance
#             (bench/cure_scale.py): FIRE, FIRE 2.0 and the damped cure in float64 (what
#             cure.precision = "auto" takes there), FIRE in float32 (its rounding floor)
#   cure1000  at 1000x (~4.6e6 particles): FIRE in float64 and float32
#   cure      the records above that matter most, in one short call: FIRE at 100x in float64,
#             FIRE at 1000x in float64, the damped cure at 100x in float64, firecheck
#   firecure  the cure part's FIRE records alone (100x and 1000x, float64)
#   fire100   the FIRE record at 100x alone
#   fireskin  FIRE at 100x, seeds 0-2, with the list skin 0.3 and 0.6 D0 (SKINS="0.3 0.6 0.9": those) by
#             turns (bench/cure_scale.py --skin): fewer builds against longer lists
#   samples   what a sample costs beside a step (bench/samples.py): the diagnostics with their
#             atomics on one address and spread over columns, the positions read back
#   samplesprof the same at 1e4 to 5e5 with the device's own work a call (--profile), and the
#             diagnostics kernel with a particle's pairs over 1 to 32 threads (--lanes)
#   profile10 scale 10, thesis protocol, bodies together, under cProfile (bench/paper.py
#             --profile): where the host's time outside the stepping goes
#   profile1  the thesis experiment (both protocols, bodies together), warm, under cProfile
#   rebuild   the kernels of a step and of a list build at 4.6e5 particles (FIRE's cure at 100x
#             rebuilds every few steps): bench/step.py --profile, velocity Verlet in float64
#   cured     a cured body's rebuild share: 2D GRF at N = 1e6 after the default cure, RK2 and
#             velocity Verlet, 3,000 timed steps (bench/step.py --cured)
set -uo pipefail
OUT=${OUT:-out/gpu}
WORK=${WORK:-$HOME/gpu_work}
mkdir -p "$OUT" "$WORK"
export GRFSIM_COMMIT=${GRFSIM_COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo unknown)}
export PYTHONUNBUFFERED=1
quiet() { grep -v "^Module\|^Warp"; }
nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null
iso() {  # scale seeds protocol timeout [bodies]: the size study's records, CP first; each cured
  # body stashed in $WORK/stash (not packed): a body cut short goes on after its cure in the
  # next call on the same machine (calls back to back keep it)
  timeout "$4" python3 bench/isotropy_size.py --scale "$1" --seeds $2 --protocol "$3" --bodies ${5:-cp grf} \
    --device cuda:0 --out "$W/bodies" --json "$W/size_cuda.json" --stash "$WORK/stash" 2>&1 | quiet
}
paper() {  # scale seeds protocol timeout jobs together|no-together name [bench/paper.py's options]
  timeout "$4" python3 bench/paper.py --scale "$1" --seeds "$2" --protocol "$3" --device cuda:0 --jobs "$5" \
    --"$6" --out "$W/bodies_$7" --json "$W/paper_$7_cuda.json" "${@:8}" 2>&1 | quiet
}

part() {
  W="$WORK/$1"
  mkdir -p "$W"
  case "$1" in
    check)
      timeout 150 python3 bench/cross_device.py --compare bench/data/cross_device_cpu.npz \
        --json "$W/cross_device.json" 2>&1 | quiet ;;
    fill)
      timeout 120 python3 bench/fill.py --device cuda:0 --case large2d large3d --json "$W/fill_cuda.json" 2>&1 | quiet ;;
    step)
      timeout 200 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 16000000 \
        --method rk2 velocity_verlet --pair-once both --json "$W/step2d.json" 2>&1 | quiet
      timeout 120 python3 bench/step.py --device cuda:0 --dimension 3 --scene banded --n 8000000 \
        --method rk2 velocity_verlet --pair-once on --json "$W/step3d.json" 2>&1 | quiet ;;
    paper)
      paper thesis 3 both 150 1 together cold
      paper thesis 3 both 100 1 together warm
      paper thesis 3 both 120 1 no-together apart ;;
    paper10) paper 10 3 both 300 1 together scale10 ;;
    paper4) paper thesis 3 both 240 4 no-together jobs4 ;;
    lanes)
      timeout 240 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 10000 50000 100000 200000 \
        --method rk2 --pair-once both --pair-lanes 1 2 4 8 --steps 2000 --json "$W/step_lanes.json" 2>&1 | quiet ;;
    paperonce)  # the thesis experiment, two-sided sums then each pair once (every simulation under 1e6)
      paper thesis 3 both 150 1 together two_sided_cold --pair-once-below 0
      paper thesis 3 both 100 1 together two_sided_warm --pair-once-below 0
      paper thesis 3 both 150 1 together once_cold --pair-once-below 1000000
      paper thesis 3 both 100 1 together once_warm --pair-once-below 1000000 ;;
    fastmath)  # float32 with Warp's fast math: its errors beside plain float32's (bench/accuracy.py), and
      # scale 10 with it, cold then warm
      timeout 240 python3 bench/accuracy.py --device cuda:0 --spp 20 50 100 --methods rk2 \
        --precision float32 float32_fast float64 --json "$W/accuracy_cuda.json" 2>&1 | quiet
      paper 10 3 both 200 1 together scale10_fast_cold --kernel-options '{"fast_math": true}'
      paper 10 3 both 150 1 together scale10_fast --kernel-options '{"fast_math": true}' ;;
    fastmath2)  # the fastmath part's accuracy, then scale 10 without fast math, cold then warm (a call's pair)
      timeout 240 python3 bench/accuracy.py --device cuda:0 --spp 20 50 100 --methods rk2 \
        --precision float32 float32_fast float64 --json "$W/accuracy_cuda.json" 2>&1 | quiet
      paper 10 3 both 200 1 together scale10_cold
      paper 10 3 both 150 1 together scale10 ;;
    warmcold)  # on a fresh machine: grfsim warmup, then the thesis experiment and scale 10 as a first run
      timeout 200 python3 -m grfsim.cli warmup --device cuda:0 2>&1 | quiet | tail -2
      paper thesis 3 both 100 1 together after_warmup
      paper 10 3 both 200 1 together scale10_after_warmup ;;
    stepopts)  # a cured body's step with the erf cut where it rounds to +-1 (the CPU's default) or not
      # (CUDA's), and with fast math, at the thesis's test size and scale 10's
      timeout 300 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 24000 240000 --cured \
        --method rk2 --erf-tails all none --kernel-options '{}' '{"fast_math": true}' --steps 3000 \
        --json "$W/step_opts.json" 2>&1 | quiet | grep -v '^{' ;;
    stepprof)  # a cured body's RK2 step, kernel by kernel, at the thesis's test size and scale 10's
      timeout 200 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 24000 240000 --cured \
        --method rk2 --pair-once both --profile --steps 2000 --json "$W/step_profile.json" 2>&1 | quiet | grep -v '^{' ;;
    paper10once)  # scale 10 the same two ways, in one call
      paper 10 3 both 200 1 together two_sided --pair-once-below 0
      paper 10 3 both 200 1 together once --pair-once-below 1000000 ;;
    linear)
      timeout 300 python3 bench/linear.py --device cuda:0 --sizes 1e4 1e5 1e6 --matvecs float64 float32 \
        --json "$W/linear_cuda.json" 2>&1 | quiet ;;
    delta1) iso 1 "0 1 2 3 4" both 300 ;;
    delta10) iso 10 "0 1 2 3 4" both 540 ;;
    delta100) iso 100 "0 1 2" none 400 ;;
    delta1000) iso 1000 "0" none 540 ;;
    delta1000cp) iso 1000 "0" none 570 cp ;;
    delta1000grf) iso 1000 "${SEEDS:-0}" none 570 grf ;;
    delta100cp) iso 100 "0" none 200 cp ;;
    qs100) iso 100 "0 1 2" quasi_static 570 ;;
    seam)
      timeout 270 python3 bench/step.py --device cuda:0 --dimension 2 3 --scene banded --n 1000000 --seam 5 \
        --json "$W/seam_cuda.json" 2>&1 | quiet ;;
    samples)
      timeout 150 python3 bench/samples.py --device cuda:0 --n 1e4 5e4 2e5 5e5 --slots 1 256 \
        --json "$W/samples_cuda.json" 2>&1 | quiet ;;
    samplesprof)
      timeout 120 python3 bench/samples.py --device cuda:0 --n 1e4 5e4 2e5 5e5 --slots 256 --lanes 0 1 2 4 8 16 --profile \
        --json "$W/samples_profile_cuda.json" 2>&1 | quiet ;;
    profile10)
      timeout 240 python3 bench/paper.py --scale 10 --seeds 3 --protocol thesis --device cuda:0 --together \
        --profile "$W/profile10.txt" --json "$W/paper_profile10_cuda.json" 2>&1 | quiet | tail -4 ;;
    rebuild)
      timeout 150 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 460000 --profile \
        --method velocity_verlet --precision float64 --steps 500 --json "$W/rebuild_cuda.json" 2>&1 | quiet ;;
    cured)
      timeout 150 python3 bench/step.py --device cuda:0 --dimension 2 --scene banded --n 1000000 --cured \
        --method rk2 velocity_verlet --steps 3000 --json "$W/step2d_cured.json" 2>&1 | quiet ;;
    floors)
      timeout 120 python3 bench/floors.py --device cuda:0 --json "$W/floors.json" 2>&1 | quiet ;;
    firecheck)
      timeout 120 python3 bench/fire_check.py --device cuda:0 --json "$W/fire_check.json" 2>&1 | quiet ;;
    cure100)
      cs() { timeout "$1" python3 bench/cure_scale.py --device cuda:0 --scales 100 "${@:2}" --out "$W/records" 2>&1 | quiet; }
      cs 90 --methods fire --precision float64 --json "$W/fire_f64.json"
      cs 60 --methods fire --precision float32 --max-steps 40000 --json "$W/fire_f32.json"
      cs 90 --methods fire2 --precision float64 --json "$W/fire2_f64.json"
      cs 180 --methods damped --precision float64 --max-steps 300000 --json "$W/damped_f64.json" ;;
    cure)
      cs() { timeout "$1" python3 bench/cure_scale.py --device cuda:0 "${@:2}" --out "$W/records" 2>&1 | quiet; }
      cs 80 --scales 100 --methods fire --precision float64 --rate-steps 1000
      cs 120 --scales 1000 --methods fire --precision float64 --max-steps 60000 --rate-steps 500
      cs 70 --scales 100 --methods damped --precision float64 --max-steps 150000 --rate-steps 1000
      timeout 60 python3 bench/fire_check.py --device cuda:0 --json "$W/fire_check.json" 2>&1 | quiet ;;
    firecure)
      cs() { timeout "$1" python3 bench/cure_scale.py --device cuda:0 "${@:2}" --out "$W/records" 2>&1 | quiet; }
      cs 80 --scales 100 --methods fire --precision float64 --rate-steps 1000
      cs 120 --scales 1000 --methods fire --precision float64 --max-steps 60000 --rate-steps 500 ;;
    fireskin)
      for seed in 0 1 2; do
        timeout 150 python3 bench/cure_scale.py --device cuda:0 --scales 100 --seed $seed --methods fire \
          --precision float64 --skin ${SKINS:-0.3 0.6} --rate-steps 500 --out "$W/records" 2>&1 | quiet
      done ;;
    profile1)
      timeout 100 python3 bench/paper.py --scale thesis --seeds 3 --protocol both --device cuda:0 --together \
        --json "$W/paper_warmup_cuda.json" 2>&1 | quiet | tail -2
      timeout 100 python3 bench/paper.py --scale thesis --seeds 3 --protocol both --device cuda:0 --together \
        --profile "$W/profile1.txt" --json "$W/paper_profile1_cuda.json" 2>&1 | quiet | tail -4 ;;
    fire100)
      timeout 80 python3 bench/cure_scale.py --device cuda:0 --scales 100 --methods fire --precision float64 \
        --rate-steps 1000 --out "$W/records" 2>&1 | quiet ;;
    cure1000)
      cs() { timeout "$1" python3 bench/cure_scale.py --device cuda:0 --scales 1000 "${@:2}" --out "$W/records" 2>&1 | quiet; }
      cs 200 --methods fire --precision float64 --max-steps 60000 --json "$W/fire_f64.json"
      cs 120 --methods fire --precision float32 --max-steps 30000 --json "$W/fire_f32.json" ;;
    *)
      echo "unknown part: $1 (see the head of this script)"; return 2 ;;
  esac
  tar czf "$OUT/$1.tgz" -C "$WORK" "$1"
}

[ $# -gt 0 ] || { sed -n "2,70p" "$0"; exit 2; }
for p in "$@"; do
  echo "== $p $(date +%T)"
  part "$p"
done
