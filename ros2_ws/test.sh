#!/usr/bin/env bash
# Run every test: the packages' own tests (lint, units) and the system tests in tests/.
# Called by `make test` after the bootstrap.
set -euo pipefail
WS_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO_DIR="$(cd "${WS_DIR}/.." && pwd)"
# shellcheck source=/dev/null
source "${WS_DIR}/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-77}"
cd "${REPO_DIR}"
exec python -m pytest "$@"
