#!/usr/bin/env bash
# Run a parameter sweep on a local Ray (loopback-only network namespace) or, with
# --address, on an existing cluster. Called by `make sweep SWEEP=config/sweeps/<name>.yaml`
# after the bootstrap; extra arguments go to python -m neck_bringup.sweep.
set -euo pipefail
WS_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO_DIR="$(cd "${WS_DIR}/.." && pwd)"
# shellcheck source=/dev/null
source "${WS_DIR}/env.sh"
cd "${REPO_DIR}"
if [[ $# -lt 1 || -z "$1" ]]; then
  echo "usage: make sweep SWEEP=config/sweeps/<name>.yaml [SWEEP_ARGS='--num-cpus 2']" >&2
  exit 2
fi
exec python -m neck_bringup.sweep "$@"
