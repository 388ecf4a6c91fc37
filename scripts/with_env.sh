#!/usr/bin/env bash
# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
#
# Run a command inside the project's environment: .venv activated, install/ sourced,
# rmw_fastrtps_cpp selected with the crane's Fast DDS profile (config/fastdds.xml: UDP, no shared
# memory), and a ROS domain of its own so that runs do not cross.
set -eo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/.venv/bin/activate"
# the ROS 2 tools of make setup, where it installed them
if [ -f "$ROOT/.ros2-tools/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$ROOT/.ros2-tools/setup.bash"
fi
# shellcheck disable=SC1091
source "$ROOT/install/setup.bash"
# the message packages of the wheels live in the venv: ros2 interface and launch find them there
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$ROOT/.venv:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$ROOT/.venv" ;;
esac
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 90) + 10 ))}     # 10..99: a valid id of its own
# no shared-memory transport in any process (docs/hardware.md): the profile, and a discovery range
# other than LOCALHOST, for which rmw_fastrtps adds shared memory whatever the profile says
export FASTRTPS_DEFAULT_PROFILES_FILE=${FASTRTPS_DEFAULT_PROFILES_FILE:-$ROOT/config/fastdds.xml}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-SUBNET}
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
cd "$ROOT"
exec "$@"
