# Sourced by the scripts: the venv and the workspace overlay, as a ROS user's
# `source ros_ws/install/setup.bash` would give.
root="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
case $- in *u*) had_nounset=1; set +u ;; *) had_nounset= ;; esac  # colcon's scripts need it off
# shellcheck disable=SC1091
source "$root/.venv/bin/activate"
# shellcheck disable=SC1091
source "$root/ros_ws/install/setup.bash"
[ -n "$had_nounset" ] && set -u
unset had_nounset
