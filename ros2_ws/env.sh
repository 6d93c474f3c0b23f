# Source this file (bash) to use the neck workspace: `source ros2_ws/env.sh`.
# Sets up the venv with the ROS 2 Jazzy wheels, the built workspace overlay, and keeps DDS on
# this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Pass --no-install to skip the
# overlay (used by bootstrap.sh before the first build).
_neck_ws="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
_neck_venv="${_neck_ws}/venv"
export VIRTUAL_ENV="${_neck_venv}"
case ":${PATH}:" in *":${_neck_venv}/bin:"*) ;; *) export PATH="${_neck_venv}/bin:${PATH}" ;; esac
# The workspace's `ros2` (ros2_ws/bin/ros2), unless a real ros2cli is installed.
if ! command -v ros2 >/dev/null 2>&1; then export PATH="${_neck_ws}/bin:${PATH}"; fi
# The wheels' shared libraries live in venv/lib and site-packages/ros_*.libs. Setting the path
# here (instead of ros_wheels_bootstrapper re-executing every Python process) keeps child
# processes and signal handling simple.
_neck_site="${_neck_venv}/lib/python3.11/site-packages"
_neck_ld="${_neck_venv}/lib"
for _d in "${_neck_site}"/ros_*.libs; do [[ -d "${_d}" ]] && _neck_ld="${_neck_ld}:${_d}"; done
export LD_LIBRARY_PATH="${_neck_ld}${LD_LIBRARY_PATH:+:${LD_LIBRARY_PATH}}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export AMENT_PREFIX_PATH="${_neck_venv}${AMENT_PREFIX_PATH:+:${AMENT_PREFIX_PATH}}"
export CMAKE_PREFIX_PATH="${_neck_venv}${CMAKE_PREFIX_PATH:+:${CMAKE_PREFIX_PATH}}"
export ROS_DISTRO=jazzy
export ROS_VERSION=2
export ROS_PYTHON_VERSION=3
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# DDS stays on the loopback interface; every script picks its own domain on top of this.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export NECK_REPO="$(cd "${_neck_ws}/.." && pwd)"
# ...and binds to it: Fast DDS transports restricted to 127.0.0.1 and shared memory (the
# discovery range alone leaves sockets on every interface; see config/dds/fastdds_loopback.xml).
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-${NECK_REPO}/config/dds/fastdds_loopback.xml}"
export FASTDDS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE:-${FASTRTPS_DEFAULT_PROFILES_FILE}}"
if [[ "${1:-}" != "--no-install" && -f "${_neck_ws}/install/local_setup.bash" ]]; then
  # colcon's setup scripts read unset variables: relax `set -u` while sourcing them.
  case $- in *u*) _neck_nounset=1; set +u ;; *) _neck_nounset=0 ;; esac
  # shellcheck source=/dev/null
  source "${_neck_ws}/install/local_setup.bash"
  [[ ${_neck_nounset} -eq 1 ]] && set -u
fi
unset _neck_ws _neck_venv _neck_site _neck_ld _d _neck_nounset
