# Sourced by tools/env.sh after the installs (and by test/test_ros2cli.py on its own): exports
# the environment the ROS nodes and the ros2 command line need for the venv ALQG_VENV. A value
# the user has set is kept, except PATH and AMENT_PREFIX_PATH, which get the venv in front.
export PATH="$ALQG_VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$ALQG_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# Threaded OpenBLAS makes the small per-step solves slower and noisier (ENVIRONMENT.md).
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
export MPLBACKEND=${MPLBACKEND:-Agg}
# A workspace's setup.bash sets the distribution's name; the PyPI wheels do not, and `ros2
# doctor` fails two checks without it.
export ROS_DISTRO=${ROS_DISTRO:-jazzy}
# Keep every graph this project starts on this machine unless the user says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
