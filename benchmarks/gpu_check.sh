#!/usr/bin/env bash
# The GPU checks of docs/population.md in one command, for a session lent a GPU machine.
#
# Here: `bash benchmarks/gpu_wheels.sh` once, then, through the device tool, from the
# repository root with `.whl` carried:
#
#     bash benchmarks/gpu_check.sh         # ~3-5 min after the machine has started
#
# It installs the carried wheels into /tmp/site, prints the GPU and the software, runs the
# tests marked gpu (tests/population/test_population_gpu.py) and then `benchmarks/population.py --device
# cuda --agents 1 8 16 32 64`, and writes both logs to $OUT (gpu_tests.log,
# population_cuda.log), which the device tool brings back. benchmarks.md keeps the table with
# the device it names. GPU_CHECK_AGENTS and GPU_CHECK_BENCH_ARGS change the benchmark's
# agents and other flags; DEVICE=cpu runs the same script on a machine without a GPU (where
# the gpu tests skip), which is how a test here checks it; GPU_CHECK_WHEELS names another
# folder of wheels than .whl.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/gpu_check}
mkdir -p "$OUT"
PY=${PYTHON:-python3}
DEVICE=${DEVICE:-cuda}
WHEELS=${GPU_CHECK_WHEELS:-.whl}
if [ -d "$WHEELS" ]; then
    "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
        --target /tmp/site "$WHEELS"/*.whl || exit 1
    export PYTHONPATH="/tmp/site${PYTHONPATH:+:$PYTHONPATH}"
fi
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
"$PY" - <<'PYEOF' 2>&1 | tee "$OUT/gpu_tests.log"
import sys, torch, gymnasium, mujoco, stable_baselines3
print("python", sys.version.split()[0], "| torch", torch.__version__, "| cuda", torch.version.cuda,
      "|", torch.cuda.get_device_name() if torch.cuda.is_available() else "no CUDA device")
print("gymnasium", gymnasium.__version__, "| mujoco", mujoco.__version__, "| sb3", stable_baselines3.__version__)
PYEOF
"$PY" -m pytest -p no:cacheprovider -m gpu -q -rs tests/population/test_population_gpu.py 2>&1 \
    | tee -a "$OUT/gpu_tests.log"
tests=${PIPESTATUS[0]}
# shellcheck disable=SC2086  # the extra flags are words
"$PY" benchmarks/population.py --device "$DEVICE" --agents ${GPU_CHECK_AGENTS:-1 8 16 32 64} \
    ${GPU_CHECK_BENCH_ARGS:-} 2>&1 | tee "$OUT/population_cuda.log"
bench=${PIPESTATUS[0]}
echo "gpu_check: tests exit $tests, benchmark exit $bench; logs in $OUT"
[ "$tests" -eq 0 ] && [ "$bench" -eq 0 ]
