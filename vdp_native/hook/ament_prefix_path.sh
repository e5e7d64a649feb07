# the package on AMENT_PREFIX_PATH, where `ros2 run` and the launcher look it up
_colcon_prepend_unique_value AMENT_PREFIX_PATH "$COLCON_CURRENT_PREFIX"
