# Source me (bash): the suite's venv and built workspace, as `source install/setup.bash`
# would give on a full ROS 2 install. Used by every Makefile target that runs code.
_mic_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "${_mic_root}/.venv/local_setup.bash" ]; then
  echo "tools/env.sh: no venv yet: run 'make setup' first" >&2
  return 1 2>/dev/null || exit 1
fi
. "${_mic_root}/.venv/local_setup.bash"
if [ -f "${_mic_root}/ros2_ws/install/setup.bash" ]; then
  # colcon's setup scripts read unset variables: relax nounset while sourcing them.
  case $- in *u*) _mic_nounset=1; set +u ;; esac
  . "${_mic_root}/ros2_ws/install/setup.bash"
  [ -n "${_mic_nounset:-}" ] && set -u
  unset _mic_nounset
fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export PYTHONDONTWRITEBYTECODE=1
unset _mic_root
