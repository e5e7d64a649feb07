"""The paper's deterministic controllers (FF, FB, C) as swappable ROS 2 nodes."""
