"""DPC: a learned feedback policy trained by differentiable predictive control."""

from vdp_plant.parameters import Parameter

# The policies the node can take (its `policy` parameter, the sweep axis of that name).
POLICIES = ('conditioned', 'per-case')

# The node's own parameters beside every controller's (declared once: the node declares
# them, the launcher's parameter catalogue reads them).
PARAMETERS = {
    'policy': Parameter('conditioned', "'conditioned': the one shipped policy for every (mu, "
                        "lam); 'per-case': the shipped policy trained for this (mu, lam)"),
    'checkpoint': Parameter('', "DPC checkpoint; '' takes the shipped policy the policy "
                            'parameter names'),
    'dt': Parameter(0.01, "the loop's step, s: the policy was trained with the force held "
                    'over it'),
}
