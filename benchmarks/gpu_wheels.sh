#!/usr/bin/env bash
# Download, here, the wheels that the device tool's GPU machine lacks for benchmarks/gpu_check.sh.
#
#     bash benchmarks/gpu_wheels.sh        # writes .whl/ (git-ignored), ~10 MB
#
# The GPU machine (the workplace's 'cuda' image: Python 3.12, its own CUDA torch, numpy, pandas,
# matplotlib, tensorboard, pytest, pytest-timeout, absl-py, etils, cloudpickle, imageio, rich,
# tqdm, pyyaml, Jinja2) reaches no package index, so what the population, its tests and its
# benchmark import beyond that image travels as wheels: the tasks (gymnasium, MuJoCo,
# gymnasium-robotics, whose registry the wrappers read at import) and SB3. The versions are
# pyproject.toml's pins; --no-deps because each one's needs are either here or in the image.
set -euo pipefail
cd "$(dirname "$0")/.."
WHEELS=(
    gymnasium==1.4.0
    farama-notifications==0.0.6
    mujoco==3.11.0
    glfw==2.11.1
    PyOpenGL==4.0.0
    gymnasium-robotics==1.4.2
    pettingzoo==1.28.0
    stable-baselines3==2.9.2
)
PY=${PYTHON:-python3}
rm -rf .whl
"$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
    --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform manylinux1_x86_64 \
    -d .whl "${WHEELS[@]}"
ls .whl
