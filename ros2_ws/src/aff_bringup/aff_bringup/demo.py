"""
``aff-sitl demo``: the paper scenario in its three guidance modes, and the Fig. 7 chain.

With the helicopter the adaptive mode flies once more through the paper's whole SITL chain
(its Fig. 7: emulated sensors, the EKF, a healthy datalink between the two computers).

The modes are independent runs, each its own ``aff-sitl run`` process in its own ROS domain,
so they can fly at the same time (``--jobs``): a lockstep graph waits on DDS round trips
much of the time and keeps about 1.4 cores busy, so three at once finish sooner even on two
cores, and lockstep makes their results the same whichever way they are run.

Output: each child's progress lines (they carry the mode's label) as they come, its summary
table as one block when it ends. Ctrl-C (or SIGTERM) reaches every child once, so each
finalises its bag; a child that fails stops the others.
"""

import argparse
import os
import signal
import subprocess
import sys
import threading
import time

from aff_common.choices import PAPER_GUIDANCE_MODES

from .orchestrator import patience, session_child

MODES = PAPER_GUIDANCE_MODES  # the paper's three, whatever plug-in laws are installed
CHAIN = 'fig7_chain'
CHAIN_FLAGS = {'navigation': 'ekf', 'sensors': 'gtmax', 'datalink': 'default'}
"""The paper's whole SITL chain (its Fig. 7): emulated sensors, the EKF, a healthy datalink."""


def runs(plant):
    """
    Return the demo's runs, ``{name: (guidance mode, run flags over the demo's own)}``.

    The Fig. 7 chain flies with the helicopter only: its sensors emulate a rotorcraft's.
    """
    named = {mode: (mode, {}) for mode in MODES}
    if plant == 'helicopter':
        named[CHAIN] = ('adaptive', CHAIN_FLAGS)
    return named
CHILD_GRACE_S = 120.0  # a child stops its nodes one by one, each with its own escalation


class ModeRun:
    """One ``aff-sitl run`` child: its process and its output, forwarded to ``stream``."""

    def __init__(self, mode, command, stream, lock):
        self.mode, self.stream, self.lock = mode, stream, lock
        self.block = []
        # A session of its own: the terminal's Ctrl-C reaches the child only through us,
        # once, and the child's own cleanup is never interrupted twice.
        self.popen = subprocess.Popen(command, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                      text=True, start_new_session=True,
                                      preexec_fn=session_child(signal.SIGINT))
        self.reader = threading.Thread(target=self._forward, daemon=True)
        self.reader.start()

    def _forward(self):
        for line in self.popen.stdout:
            if line.startswith(f'[{self.mode}]'):
                self._write(line)
            else:
                self.block.append(line)

    def _write(self, text):
        with self.lock:
            self.stream.write(text)
            self.stream.flush()

    def finish(self):
        """After the child has exited: print what it said at the end; return its exit code."""
        self.reader.join(10)
        self._write(''.join(self.block))
        return self.popen.returncode

    def interrupt(self):
        """Ctrl-C, as a user would give it to a single run."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)

    def wait_or_kill(self):
        """Wait for an interrupted child; kill it if it hangs (its nodes then stop too)."""
        try:
            self.popen.wait(CHILD_GRACE_S * patience())
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()


def run_args(name, args):
    """Return the demo's arguments with the flags of run ``name`` (of :func:`runs`)."""
    return argparse.Namespace(**{**vars(args), **runs(args.plant)[name][1]})


def run_command(name, out_dir, args):
    """Return the ``aff-sitl run`` command line of one run with the demo's flags."""
    args = run_args(name, args)
    command = [sys.executable, '-m', 'aff_bringup.cli', 'run', '--scenario', 'paper_box',
               '--guidance', runs(args.plant)[name][0], '--out', out_dir, '--plant', args.plant,
               '--mode', args.mode, '--seed', str(args.seed), '--processes', args.processes]
    for flag, value in (('--duration', args.duration), ('--config', args.config),
                        ('--realtime-factor', args.realtime_factor),
                        ('--navigation', getattr(args, 'navigation', None)),
                        ('--sensors', getattr(args, 'sensors', None)),
                        ('--datalink', args.datalink)):
        if value is not None:
            command += [flag, str(value)]
    return command + (['--no-plot'] if args.no_plot else [])


def run_in_parallel(commands, jobs, stream=sys.stdout):
    """
    Run ``commands`` ({mode: argv}) ``jobs`` at a time; return {mode: exit code}.

    The first child that fails stops the others (they are interrupted and finalise their
    bags), and the modes not yet started are not started. KeyboardInterrupt likewise, after
    which it is raised again.
    """
    lock = threading.Lock()
    waiting, running, codes = list(commands), {}, {}

    def stop_all():
        for child in running.values():
            child.interrupt()
        for mode, child in running.items():
            child.wait_or_kill()
            codes[mode] = child.finish()
        running.clear()

    def interrupted(*_):
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, interrupted)
    try:
        while waiting or running:
            while waiting and len(running) < jobs:
                mode = waiting.pop(0)
                running[mode] = ModeRun(mode, commands[mode], stream, lock)
            for mode in [m for m, child in running.items() if child.popen.poll() is not None]:
                codes[mode] = running.pop(mode).finish()
                if codes[mode] != 0:
                    waiting.clear()
                    stop_all()
            time.sleep(0.2)
    except KeyboardInterrupt:
        stop_all()
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    return codes
