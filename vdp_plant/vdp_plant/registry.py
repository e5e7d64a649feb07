"""Which package, executable and node class implement each controller.

The launcher starts executables by (package, executable), exactly as
`ros2 run` does; the composed mode imports the node classes instead.
"""

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class ControllerSpec:
    package: str
    executable: str
    node_name: str
    node_class: str  # 'module:Class'
    uses_gains: bool
    extra_topics: tuple = ()  # step topics this controller adds, recorded too

    def load_class(self):
        module, name = self.node_class.split(':')
        return getattr(importlib.import_module(module), name)


CONTROLLERS = {
    'ff': ControllerSpec('vdp_controllers', 'ff', 'ff_controller',
                         'vdp_controllers.ff_node:FeedforwardController', False),
    'fb': ControllerSpec('vdp_controllers', 'fb', 'fb_controller',
                         'vdp_controllers.fb_node:FeedbackController', True),
    'c': ControllerSpec('vdp_controllers', 'combined', 'combined_controller',
                        'vdp_controllers.combined_node:CombinedController', True),
    'pidoc': ControllerSpec('vdp_pidoc', 'pidoc', 'pidoc_controller',
                            'vdp_pidoc.pidoc_node:PidocController', True, ('/vdp/reference',)),
}

PLANT = ('vdp_plant', 'plant', 'plant')
RECORDER = ('vdp_plant', 'recorder', 'recorder')
COMPOSED = ('vdp_plant', 'composed')
