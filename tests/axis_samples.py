"""A sample of every loop variable (vdp_bringup/axes.py), for the tests that set each one
and read it back: tests/unit/test_axes.py (every axis, from the node parameters) and
tests/ros/test_axes_over_dds.py (the loop's, from bags recorded over DDS)."""

from vdp_controllers.laws import peak_feedforward_force

# For each axis: a controller it means something for, a value off the nominal, and the
# variant a bag of that run records.
SAMPLES = {
    'noise_std': ('c', '0.05', {'noise_std': 0.05, 'noise_seed': 0}),
    'noise_seed': ('c', '7', {}),  # without noise, a seed changes nothing
    'quantization': ('c', '0.01', {'quantization': 0.01}),
    'delay_steps': ('c', '2', {'delay_steps': 2}),
    'force_limit': ('c', '40', {'force_limit': 40.0}),
    'disturbance': ('c', 'step:0.5:20', {'disturbance': 'step:0.5:20:1'}),
    'dt': ('c', '0.02', {'dt': 0.02}),
    'model_mu': ('c', '0.7', {'model_mu': 0.7}),
    'model_mu_ratio': ('c', '0.5', {'model_mu': 0.5}),  # of mu = 1: read back as model_mu
    'force_limit_ratio': ('c', '1.5', {'force_limit': 1.5 * peak_feedforward_force(1.0, 5.0)}),
    'gains': ('fb', 'lqr', {'gains': 'lqr'}),
    'mode': ('pidoc', 'feedback', {'mode': 'feedback'}),
    'policy': ('dpc', 'per-case', {'policy': 'per-case'}),
    'clock': ('c', 'wall', {'clock': 'wall'}),
    'real_time_factor': ('c', '2', {'real_time_factor': 2.0}),
    'step_delay': ('c', '0.004', {'step_delay': 0.004}),
    'backend': ('c', 'direct', {}),  # the same bag: not a variant
    'composed': ('c', 'true', {}),  # in lockstep composed or not is the same bag
    'cpu_load': ('c', '1', {'cpu_load': 1}),
    'rt_priority': ('c', '10', {'rt_priority': 10}),
    'loop_cpus': ('c', '1-1', {'loop_cpus': '1'}),  # read back in taskset's canonical text
    'plant': ('c', 'native', {'plant': 'native'}),
}


