#!/usr/bin/env bash
# The main job (README): a bag-recorded run of the node graph. Called by `make validate`.
set -euo pipefail
WS_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "${WS_DIR}/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-88}"
cd "${WS_DIR}/.."
exec python -m neck_bringup.main_job "$@"
