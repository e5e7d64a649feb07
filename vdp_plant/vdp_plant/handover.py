"""Which controller answers each step, when several run side by side: the active one,
a switch requested at run time, and the scheduled switches.  Pure: the plant node asks
it at every step boundary, as ros2_control's controller manager switches between
updates."""

from .errors import ParameterError
from .validation import finite_number


def parse_standby(text: str) -> tuple[str, ...]:
    """'fb_controller;c_controller' -> ('fb_controller', 'c_controller')."""
    return tuple(filter(None, (part.strip() for part in text.split(';'))))


def parse_switches(text: str) -> list[tuple[float, str]]:
    """'20:fb_controller;35:ff_controller' -> [(20.0, 'fb_controller'), ...], in time order."""
    switches = []
    for item in filter(None, (part.strip() for part in text.split(';'))):
        when, sep, node = item.partition(':')
        if not sep or not node:
            raise ParameterError(f"switch_at: must be 'T:NODE;T:NODE', got {text!r}")
        switches.append((finite_number('switch_at', when, nonnegative=True), node))
    return sorted(switches)


class Handover:
    """The active controller node ('' = whichever answers) and the switches to come."""

    def __init__(self, active: str, schedule: list[tuple[float, str]],
                 standby: tuple[str, ...] = ()):
        self.active = active
        self.requested: str | None = None
        self.schedule = list(schedule)
        # Every controller a switch may hand over to must be there before step 0: those of
        # the schedule, and those side by side for a switch at run time (a switch to one
        # whose run info had not yet come would be refused).
        self.awaited = {node for _, node in schedule} | set(standby)
        self.controllers: set[str] = set()  # the controller nodes that announced themselves

    def refusal(self, node: object) -> str | None:
        """Why a switch to `node` is refused, or None: only a controller of this run that
        has announced itself can take over."""
        if isinstance(node, str) and node in self.controllers:
            return None
        known = ', '.join(sorted(self.controllers)) or 'none has announced itself yet'
        return f'active_controller: {node!r} is not a controller of this run; it has {known}'

    def request(self, node: str) -> None:
        """A switch asked for at run time: it takes effect at the next step boundary."""
        self.requested = node

    def announced(self, node: str) -> None:
        """A controller node has announced itself."""
        self.controllers.add(node.lstrip('/'))
        self.awaited.discard(node.lstrip('/'))

    def at_step(self, t: float) -> str:
        """The controller that answers the step at t: a requested switch first, then every
        scheduled one due by t."""
        if self.requested is not None:
            self.active, self.requested = self.requested, None
        while self.schedule and self.schedule[0][0] <= t + 1e-12:
            self.active = self.schedule.pop(0)[1]
        return self.active
