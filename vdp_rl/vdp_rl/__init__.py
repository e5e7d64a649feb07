"""The model-free baseline: a SAC policy trained in the loop's gymnasium environment
(vdp_gym), and its controller node (docs/rl.md)."""

from vdp_plant.parameters import Parameter

# The node's own parameters beside every controller's (declared once: the node declares
# them, the launcher's parameter catalogue reads them).
PARAMETERS = {
    'checkpoint': Parameter('', "RL checkpoint; '' takes the shipped policy"),
    'dt': Parameter(0.01, "the loop's step, s: the policy was trained with the force held "
                    'over it'),
}
