"""Which controller answers each step: requests, the schedule, refusals."""

import pytest

from vdp_plant.errors import ParameterError
from vdp_plant.handover import Handover, parse_standby, parse_switches


def test_schedule_and_requests_take_effect_at_step_boundaries():
    handover = Handover('ff_controller', parse_switches('2:c_controller;1:fb_controller'))
    assert handover.awaited == {'fb_controller', 'c_controller'}
    assert [handover.at_step(t) for t in (0.0, 0.99, 1.0, 1.5, 2.0)] == \
        ['ff_controller', 'ff_controller', 'fb_controller', 'fb_controller', 'c_controller']
    handover.request('ff_controller')
    assert handover.active == 'c_controller'  # not before the next step
    assert handover.at_step(2.01) == 'ff_controller'


def test_only_an_announced_controller_can_take_over():
    handover = Handover('', [])
    assert 'none has announced itself yet' in handover.refusal('c_controller')
    handover.announced('/c_controller')
    handover.announced('/ff_controller')
    assert handover.refusal('c_controller') is None
    assert handover.refusal('cc') == \
        "active_controller: 'cc' is not a controller of this run; it has c_controller, " \
        'ff_controller'
    assert handover.refusal(3) is not None


def test_a_bad_schedule_is_one_line():
    with pytest.raises(ParameterError, match="switch_at: must be 'T:NODE;T:NODE'"):
        parse_switches('20-fb')


def test_the_controllers_side_by_side_are_awaited_before_step_0():
    """A standby controller must have announced itself before the run starts: a switch
    to it at run time is then never refused for want of its run info."""
    handover = Handover('ff_controller', [], parse_standby('c_controller; fb_controller;'))
    assert handover.awaited == {'c_controller', 'fb_controller'}
    handover.announced('/c_controller')
    handover.announced('/fb_controller')
    assert not handover.awaited and handover.refusal('fb_controller') is None
