"""The run's parameters as a ROS parameter file, the one every node of the run reads."""

from pathlib import Path

import yaml

from vdp_plant.topics import PLANT_NODE, RECORDER_NODE

from ..controllers import CONTROLLERS


def write_params_file(folder, config):
    """The run's parameters as a ROS parameter file, one section per node."""
    params = config.node_parameters()
    document = {f'/{PLANT_NODE}': {'ros__parameters': params['plant']},
                f'/{RECORDER_NODE}': {'ros__parameters': params['recorder']}}
    for controller in config.controllers():
        spec = CONTROLLERS[controller]
        values = dict(params['controller'])
        if not spec.uses_gains:
            values.pop('gains', None)
        elif 'gains' not in values:
            values['gains'] = config.gains
        document[f'/{spec.node_name}'] = {'ros__parameters': values}
    path = Path(folder, 'params.yaml')
    path.write_text(yaml.safe_dump(document, sort_keys=True))
    return str(path)
