# Sourced by the scripts: the venv and the workspace overlay, as a ROS user's
# `source ros_ws/install/setup.bash` would give.
root="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
# shellcheck disable=SC1091
source "$root/.venv/bin/activate"
# shellcheck disable=SC1091
source "$root/ros_ws/install/setup.bash"
