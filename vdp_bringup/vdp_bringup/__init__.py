"""Bringing the loop up and studying it: launch and parameter files, the run launcher,
sweeps, the vdp command and the offline analysis."""
