#!/usr/bin/env bash
# Installs the Debian packages the build needs. Idempotent: checks first, runs `apt-get update`
# only when something is missing, never prompts. Run as root (CI is root) or with sudo available.
set -euo pipefail

# gcc/g++/libc6-dev: the linker, and ipopt-sys's C++ shim.
# coinor-libipopt-dev: Ipopt 3.11.9 with MUMPS (the OCP solver).
# cmake, libclang-dev: ipopt-sys builds its shim with cmake and runs bindgen.
# pkg-config, libssl-dev: ipopt-sys's build-dependencies (curl/openssl, for a download fallback that
#   is never used here) compile unconditionally.
# libopenblas0-serial: replaces the reference BLAS under MUMPS (-20% per IPOPT iteration, measured).
# python3, python3-venv: the Python package's build and tests (crates/python/test.sh makes a venv).
PACKAGES=(gcc g++ libc6-dev coinor-libipopt-dev cmake libclang-dev pkg-config libssl-dev libopenblas0-serial
  python3 python3-venv)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "deps: all Debian packages present (${PACKAGES[*]})"
  exit 0
fi

echo "deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
