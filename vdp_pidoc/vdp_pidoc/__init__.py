"""PIDOC: the physics-informed deep operator controller (paper section 3.1)."""

# The node's modes (its `mode` parameter, the sweep axis of that name): the network's
# trajectory's force alone, or with the FB law toward that trajectory.
MODES = ('feedforward', 'feedback')
