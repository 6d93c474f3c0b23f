#!/usr/bin/env bash
# The main job (README): a bag-recorded run of the node graph. Called by `make validate`.
set -euo pipefail
WS_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "${WS_DIR}/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# The main job reserves a free domain of its own (neck_bringup.dds.reserve_domain, 215-232).
cd "${WS_DIR}/.."
exec python -m neck_bringup.main_job "$@"
