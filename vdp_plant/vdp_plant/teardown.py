"""A node process's end: its stacks on a signal, and a teardown with a bound.

Once a node's work is done (the recorder's bag closed and its metadata written), what is
left is ROS teardown: destroying the nodes, which destroys the DDS participant, and
shutting the context down.  That can hang: with the PyPI Fast DDS 2.14, a participant's
destruction waits, spinning, for a discovery callback in flight to end
(`DomainParticipantImpl::set_listener`, eProsima/Fast-DDS#6513), and rclpy calls it
holding the GIL (see docs/faults.md).  A hung teardown must neither lose the run nor leave
the launcher to kill the process, so it is bounded twice:

- a watchdog thread, after TEARDOWN_LIMIT_S: one WARN line with where the teardown hangs,
  every thread's stack, then `cut_short(code, that line)`, which ends the process with
  the code it would have had;
- for a teardown that holds the GIL, where no Python thread can run: POSIX timers whose
  notify threads are plain C (`puts` of a prepared WARN line, faulthandler's stack dump,
  then `_exit(code)`), NATIVE_GRACE_S later.
"""

import ctypes
import ctypes.util
import faulthandler
import os
import signal
import sys
import sysconfig
import threading
import time
import traceback
from contextlib import contextmanager

import rclpy.logging

TEARDOWN_LIMIT_S = 3.0
NATIVE_GRACE_S = 1.0  # after TEARDOWN_LIMIT_S, for the watchdog thread to have run
STACK_DUMP_SIGNAL = signal.SIGUSR1  # every thread's Python stack to stderr
# How a persistent graph (vdp_bringup's worker) ends after a teardown it cut short.
GRAPH_CUT_SHORT_EXIT = 3


def enable_stack_dumps():
    """On STACK_DUMP_SIGNAL, write every thread's Python stack to stderr (the node's log):
    the launcher asks for it before it kills a process that hangs.  faulthandler writes
    from the signal handler itself, so a process stuck in native code answers too."""
    faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True)


def where(frame) -> str:
    """'file:line in function < its caller' of a stack's innermost frames outside the
    standard library (a wait's own frames say nothing)."""
    stdlib = sysconfig.get_paths()['stdlib']
    frames = [f for f in traceback.extract_stack(frame) if not f.filename.startswith(stdlib)] \
        if frame is not None else []
    return ' < '.join(f'{short_path(f.filename)}:{f.lineno} in {f.name}'
                      for f in reversed(frames[-2:])) or 'an unknown place'


def short_path(filename):
    """A source file by its package folder and name: rclpy/node.py."""
    return os.sep.join(filename.split(os.sep)[-2:])


def exit_now(exit_code, message=None):
    """End the process at once with `exit_code`, its output flushed (`message`, the
    teardown's WARN line, is in the log already)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(exit_code)


@contextmanager
def bounded_teardown(name, code, cut_short=exit_now, stuck_code=None):
    """Bound the teardown in the block: past TEARDOWN_LIMIT_S the process ends by
    `cut_short(code, why)`, or, where the teardown holds the GIL, by `_exit(stuck_code)`
    (default: `code`) from native timers.  `name` is the logger of the WARN line."""
    sys.stdout.flush()
    sys.stderr.flush()
    finished = threading.Event()
    tearing_down = threading.get_ident()
    native = NativeBackstop(name, code if stuck_code is None else stuck_code)

    def watch():
        if finished.wait(TEARDOWN_LIMIT_S):
            return
        native.cancel()  # this thread runs: the GIL is free, so it says more
        message = (f'teardown cut short after {TEARDOWN_LIMIT_S:g} s, hung at '
                   f'{where(sys._current_frames().get(tearing_down))}; exiting with code {code}')
        rclpy.logging.get_logger(name).warning(message)
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        cut_short(code, message)
    threading.Thread(target=watch, name='teardown-watchdog', daemon=True).start()
    native.arm(TEARDOWN_LIMIT_S + NATIVE_GRACE_S)
    try:
        yield
    finally:
        finished.set()
        native.cancel()


# --- the native backstop: POSIX timers whose notify functions are libc's -------------------

SIGEV_THREAD = 2
CLOCK_MONOTONIC = 1


class _Sigval(ctypes.Union):
    _fields_ = [('sival_int', ctypes.c_int), ('sival_ptr', ctypes.c_void_p)]


class _Sigevent(ctypes.Structure):
    """glibc's struct sigevent for SIGEV_THREAD (64 bytes on 64-bit Linux)."""
    _fields_ = [('sigev_value', _Sigval), ('sigev_signo', ctypes.c_int),
                ('sigev_notify', ctypes.c_int), ('sigev_notify_function', ctypes.c_void_p),
                ('sigev_notify_attributes', ctypes.c_void_p),
                ('_pad', ctypes.c_int * 8)]


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('it_interval', _Timespec), ('it_value', _Timespec)]


def _libc():
    libc = ctypes.CDLL(None, use_errno=True)
    if not hasattr(libc, 'timer_create'):  # glibc before 2.34 keeps it in librt
        libc = ctypes.CDLL(ctypes.util.find_library('rt'), use_errno=True)
    return libc, ctypes.CDLL(None)


class NativeBackstop:
    """Ends the process from C after a delay: a WARN line (libc `puts`, C's stdout made
    unbuffered), faulthandler's dump of every thread, then `_exit(code)`.  Nothing of it
    needs the GIL.  Where the platform lacks POSIX timers, only the dump and faulthandler's
    own exit (code 1) remain."""

    def __init__(self, name, code):
        self.name, self.code, self.timers, self.armed = name, code, [], False
        self.line = None

    def arm(self, delay_s):
        line = (f'[WARN] [{time.time() + delay_s:.9f}] [{self.name}]: teardown cut short '
                f'after {delay_s:g} s in native code holding the GIL (every thread\'s stack '
                f'follows); exiting with code {self.code}')
        self.line = ctypes.create_string_buffer(line.encode())  # kept alive while armed
        try:
            libc, process = _libc()
            process.setvbuf(ctypes.c_void_p.in_dll(process, 'stdout'), None, 2, 0)  # _IONBF
            self._timer(libc, ctypes.cast(libc.puts, ctypes.c_void_p).value,
                        _Sigval(sival_ptr=ctypes.addressof(self.line)), delay_s)
            self._timer(libc, ctypes.cast(libc._exit, ctypes.c_void_p).value,
                        _Sigval(sival_int=self.code), delay_s + 0.2)
            faulthandler.dump_traceback_later(delay_s + 0.05, file=sys.stderr)
        except (OSError, AttributeError, ValueError):
            faulthandler.dump_traceback_later(delay_s, file=sys.stderr, exit=True)
        self.armed = True

    def _timer(self, libc, function, value, delay_s):
        event = _Sigevent(sigev_value=value, sigev_notify=SIGEV_THREAD,
                          sigev_notify_function=function)
        timer = ctypes.c_void_p()
        if libc.timer_create(CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)):
            raise OSError(ctypes.get_errno(), 'timer_create')
        self.timers.append((libc, timer))
        whole, part = divmod(delay_s, 1.0)
        spec = _Itimerspec(it_value=_Timespec(int(whole), int(part * 1e9)))
        if libc.timer_settime(timer, 0, ctypes.byref(spec), None):
            raise OSError(ctypes.get_errno(), 'timer_settime')

    def cancel(self):
        if not self.armed:
            return
        self.armed = False
        faulthandler.cancel_dump_traceback_later()
        for libc, timer in self.timers:
            libc.timer_delete(timer)
        self.timers = []
