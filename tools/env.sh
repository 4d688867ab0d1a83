# Sourced by tools/run and tools/test: creates or reuses the project-local virtual environment,
# installs the pinned requirements and this package into it (non-editable, so that the ament
# index marker, package.xml and config/ land under <venv>/share as colcon would put them), and
# exports the environment the ROS nodes need.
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

export PATH="$ALQG_VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$ALQG_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# Threaded OpenBLAS makes the small per-step solves slower and noisier (ENVIRONMENT.md).
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
export MPLBACKEND=${MPLBACKEND:-Agg}
# Keep every graph this project starts on this machine unless the user says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
