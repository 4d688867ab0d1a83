# Sourced by tools/run and tools/test (and by hand: `source tools/env.sh`): sets up the
# project-local virtual environment (tools/setup_venv: creates it, installs the pinned
# requirements, this package and the ros2 command line, each only when it changed) and exports
# the environment the ROS nodes need (tools/ros_env.sh).
#
# It leaves the sourcing shell's options as they were (no errexit or nounset left behind in an
# interactive shell), and when the setup fails it returns 1 instead of ending that shell.
ALQG_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ALQG_VENV=${ALQG_VENV:-$ALQG_ROOT/.venv}
# The setup's settings go to its process even when the sourcing shell set them unexported
# (`ALQG_PYTHON=...; source tools/env.sh`), as the setup read them when it ran in this shell.
if ! ALQG_VENV=$ALQG_VENV ALQG_PYTHON=${ALQG_PYTHON:-} ALQG_ROS2CLI=${ALQG_ROS2CLI:-1} \
     ALQG_ROS2CLI_INSTALLER=${ALQG_ROS2CLI_INSTALLER:-} bash "$ALQG_ROOT/tools/setup_venv"; then
  echo "alqg: setting up $ALQG_VENV failed (see above)" >&2
  return 1 2>/dev/null || exit 1
fi
source "$ALQG_ROOT/tools/ros_env.sh"
