"""PIDOC: the physics-informed deep operator controller (paper section 3.1)."""
