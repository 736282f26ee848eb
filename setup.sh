#!/usr/bin/env bash
# Set up everything smcgen needs on a fresh Debian machine: compilers, CMake, Eigen, the
# Cortex-M and RISC-V cross compilers and emulators, Frama-C, cppcheck and valgrind (apt-get),
# and a virtual environment with the pinned Python packages (pip). Idempotent: a second run only
# checks.
set -euo pipefail
cd "$(dirname "$0")"

debs=(cmake gcc g++ clang clang-tidy cppcheck frama-c-base libclang-rt-14-dev make libeigen3-dev gcc-arm-none-eabi libnewlib-arm-none-eabi
      qemu-system-arm gcc-riscv64-unknown-elf picolibc-riscv64-unknown-elf qemu-system-misc
      valgrind python3-venv)
missing=()
for d in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$d" 2>/dev/null | grep -q "install ok installed" || missing+=("$d")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ]; then
  # FMPy without its dependencies (pyproject.toml says why); the ones it needs are in [dev]
  if ! { .venv/bin/pip install -q --upgrade pip && .venv/bin/pip install -q -e '.[dev]' &&
         .venv/bin/pip install -q --no-deps fmpy==0.3.32; } \
      > .venv/pip.log 2>&1; then
    cat .venv/pip.log >&2
    exit 1
  fi
  touch .venv/.installed
fi
echo "setup: ready (.venv/bin/smcgen)"
