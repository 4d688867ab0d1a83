# Sourced by tools/run and tools/test: creates or reuses the project-local virtual environment,
# installs the pinned requirements and this package into it (non-editable, so that the ament
# index marker, package.xml and config/ land under <venv>/share and launchers of the
# executables under <venv>/lib/alqg_ros, where colcon would put them and `ros2 run` looks),
# installs the real ros2 command line when the shared tools are there, and exports the
# environment the ROS nodes need.
set -euo pipefail
ALQG_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ALQG_VENV=${ALQG_VENV:-$ALQG_ROOT/.venv}
ALQG_PYTHON=${ALQG_PYTHON:-$(command -v python3.11 || command -v python3)}

if [ ! -x "$ALQG_VENV/bin/python" ]; then
  echo "alqg: creating $ALQG_VENV with $ALQG_PYTHON" >&2
  "$ALQG_PYTHON" -m venv "$ALQG_VENV"
fi
_req_hash=$(cat "$ALQG_ROOT/requirements.txt" "$ALQG_ROOT/constraints.txt" | sha256sum | cut -d' ' -f1)
if [ "$(cat "$ALQG_VENV/.alqg-requirements" 2>/dev/null || true)" != "$_req_hash" ]; then
  echo 'alqg: installing pinned requirements (once per change of requirements.txt)' >&2
  "$ALQG_VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r "$ALQG_ROOT/requirements.txt" -c "$ALQG_ROOT/constraints.txt" \
    2> >(grep -v 'WARNING: Location' >&2)
  echo "$_req_hash" > "$ALQG_VENV/.alqg-requirements"
fi
# Reinstall the package itself every time: it is quick and keeps <venv>/share in step.
"$ALQG_VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
  --no-build-isolation "$ALQG_ROOT" 2> >(grep -v 'WARNING: Location' >&2)
rm -rf "$ALQG_ROOT/build" "$ALQG_ROOT"/*.egg-info

# The real ros2 command line (ros2cli, no wheel on the registry) from the shared tools' Jazzy
# sources, when they are there: ../shared beside the checkout (CI, /work/main) or beside the
# worktree folder (/work/wt/NAME), or ALQG_ROS2CLI_INSTALLER. ALQG_ROS2CLI=0 skips it. Tests
# that need `ros2` skip without it (test/ros2cli_helpers.py). Installed once: the marker holds
# the installer's hash, so later runs cost one sha256 of a small script.
if [ "${ALQG_ROS2CLI:-1}" != 0 ]; then
  _ros2cli_installer=${ALQG_ROS2CLI_INSTALLER:-}
  if [ -z "$_ros2cli_installer" ]; then
    for _shared in "$ALQG_ROOT/../shared" "$ALQG_ROOT/../../shared"; do
      if [ -f "$_shared/tools/ros2cli/install" ]; then
        _ros2cli_installer=$_shared/tools/ros2cli/install
        break
      fi
    done
  fi
  if [ -n "$_ros2cli_installer" ]; then
    _ros2cli_hash=$(sha256sum "$_ros2cli_installer" | cut -d' ' -f1)
    if [ ! -x "$ALQG_VENV/bin/ros2" ] || \
       [ "$(cat "$ALQG_VENV/.alqg-ros2cli" 2>/dev/null || true)" != "$_ros2cli_hash" ]; then
      echo "alqg: installing ros2cli into $ALQG_VENV from $_ros2cli_installer" >&2
      bash "$_ros2cli_installer" "$ALQG_VENV" >&2
      echo "$_ros2cli_hash" > "$ALQG_VENV/.alqg-ros2cli"
    fi
  fi
fi

source "$ALQG_ROOT/tools/ros_env.sh"
