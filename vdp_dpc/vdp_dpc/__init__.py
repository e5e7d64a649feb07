"""DPC: a learned feedback policy trained by differentiable predictive control."""

# The policies the node can take (its `policy` parameter, the sweep axis of that name).
POLICIES = ('conditioned', 'per-case')
