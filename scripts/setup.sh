#!/usr/bin/env bash
# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
#
# make setup: a ROS 2 Jazzy environment from PyPI wheels in .venv, then colcon builds
# cdpc_interfaces and cdpc_ros into install/. Idempotent: every step is skipped when done.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
PY=${PYTHON:-python3}

say() { printf '[setup] %s\n' "$*"; }
trap 'echo "[setup] error: scripts/setup.sh failed at line $LINENO" >&2' ERR

# 1. System tools the build needs.
missing=()
command -v "$PY" >/dev/null 2>&1 || missing+=("python3")
command -v cmake >/dev/null 2>&1 || missing+=("cmake")
{ command -v g++ >/dev/null 2>&1 && command -v cc >/dev/null 2>&1; } || missing+=("g++")
command -v make >/dev/null 2>&1 || missing+=("make")
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] error: missing system tools: ${missing[*]}." >&2
  echo "[setup] On Debian/Ubuntu: sudo apt-get install cmake g++ make python3 python3-venv python3-dev" >&2
  exit 2
fi
if ! "$PY" -c 'import sys; sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 13) else 1)'; then
  echo "[setup] error: $PY is $("$PY" --version 2>&1); the ROS 2 Jazzy wheels need CPython 3.10 to 3.13." >&2
  exit 2
fi

# 2. The virtual environment with the pinned requirements.
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "$PY" -m venv "$VENV" || {
    echo "[setup] error: '$PY -m venv' failed; on Debian install python3-venv." >&2; exit 2; }
fi
req_hash=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ "$(cat "$VENV/.cdpc_requirements" 2>/dev/null)" != "$req_hash" ]; then
  say "installing pinned requirements (first run: about a minute)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt 2>&1 \
    | grep -v -e 'is ignored' -e '^$' || true
  "$VENV/bin/python" -c 'import rclpy, numpy, scipy, ruckig, can, canopen, rosbags, mujoco' \
    || { echo "[setup] error: the requirements did not install" >&2; exit 1; }
  echo "$req_hash" > "$VENV/.cdpc_requirements"
else
  say "requirements up to date"
fi

# 3. Repair the CMake export files of the wheels, which carry the wheel builder's paths.
PYINC=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
NPINC=$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
mapfile -t bad < <(grep -rl -e '/opt/python/cp3' "$VENV/share" --include='*.cmake' 2>/dev/null || true)
if [ ${#bad[@]} -gt 0 ]; then
  say "repairing ${#bad[@]} CMake export files of the ROS wheels"
  for f in "${bad[@]}"; do
    sed -i -E \
      -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#${NPINC}#g" \
      -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${PYINC}#g" "$f"
  done
fi

# 4. colcon build of both packages (the nested cdpc_interfaces is named explicitly).
src_hash=$( { find package.xml setup.py setup.cfg cdpc_interfaces config launch resource rviz -type f \
  -print0 2>/dev/null || true; } | sort -z | xargs -0 -r sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat install/.cdpc_build 2>/dev/null)" != "$src_hash" ] || [ ! -f install/setup.bash ]; then
  say "building cdpc_interfaces and cdpc_ros with colcon"
  mkdir -p log
  # shellcheck disable=SC1091
  source "$VENV/bin/activate"
  export CMAKE_PREFIX_PATH=$VENV AMENT_PREFIX_PATH=$VENV
  colcon --log-base log build --base-paths . cdpc_interfaces --symlink-install \
    --event-handlers console_start_end+ \
    --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
    > log/colcon-build.out 2>&1 || { mkdir -p log; cat log/colcon-build.out >&2;
      echo "[setup] error: colcon build failed (log/colcon-build.out)" >&2; exit 1; }
  echo "$src_hash" > install/.cdpc_build
else
  say "build up to date"
fi
# 5. The ROS 2 command-line tools and launch (ros2 launch, run, service, action, lifecycle, param,
#    topic, interface; launch_testing, launch_pytest) for the tests that drive the crane as a user
#    does: from ../shared/ros2-jazzy-tools where the machine has it, into .ros2-tools/.
TOOLS_PREFIX=$ROOT/.ros2-tools
TOOLS=""
for d in "${CDPC_ROS2_TOOLS:-}" "$ROOT/../shared/ros2-jazzy-tools" "/work/shared/ros2-jazzy-tools"; do
  if [ -n "$d" ] && [ -x "$d/install.sh" ]; then TOOLS=$(cd "$d" && pwd); break; fi
done
if [ -n "$TOOLS" ]; then
  stamp="$(cat "$TOOLS/VERSION" 2>/dev/null || echo unknown)"
  if [ "$(cat "$TOOLS_PREFIX/.cdpc_tools" 2>/dev/null)" != "$stamp" ] \
      || [ ! -f "$TOOLS_PREFIX/setup.bash" ] || [ ! -x "$VENV/bin/ros2" ]; then
    say "installing the ROS 2 command-line tools and launch from $TOOLS (first run: about 45 s)"
    mkdir -p "$TOOLS_PREFIX" log
    bash "$TOOLS/install.sh" "$VENV" "$TOOLS_PREFIX" > log/ros2-tools.out 2>&1 || {
      cat log/ros2-tools.out >&2
      echo "[setup] error: the ROS 2 tools did not install (log/ros2-tools.out)" >&2; exit 1; }
    echo "$stamp" > "$TOOLS_PREFIX/.cdpc_tools"
  else
    say "ROS 2 tools up to date"
  fi
elif command -v ros2 >/dev/null 2>&1; then
  say "using the ros2 of this machine: $(command -v ros2)"
elif [ "${CI:-}" = "true" ]; then
  echo "[setup] error: CI has no ROS 2 tools (no ../shared/ros2-jazzy-tools, no ros2 on PATH)" >&2
  exit 1
else
  say "no ROS 2 tools here (../shared/ros2-jazzy-tools or a Jazzy install): their tests are skipped"
fi
say "done: run commands with scripts/with_env.sh, or source .venv/bin/activate and install/setup.bash"
