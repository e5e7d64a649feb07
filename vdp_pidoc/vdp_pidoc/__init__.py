"""PIDOC: the physics-informed deep operator controller (paper section 3.1)."""

from vdp_plant.parameters import Parameter

# The node's modes (its `mode` parameter, the sweep axis of that name): the network's
# trajectory's force alone, or with the FB law toward that trajectory.
MODES = ('feedforward', 'feedback')

# The node's own parameters beside every controller's and the FB gains' (declared once:
# the node declares them, the launcher's parameter catalogue reads them).
PARAMETERS = {
    'checkpoint': Parameter('', "PIDOC checkpoint; '' takes the shipped network for (mu, lam)"),
    'mode': Parameter('feedforward', "'feedforward' (the paper's PIDOC) or 'feedback' (plus "
                      'the FB law toward the network trajectory)'),
}
