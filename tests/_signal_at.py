"""``python tests/_signal_at.py PHASE[:N] RUN-ARGS...``: the run command in this process, which
sends itself SIGTERM the N-th time (default the 1st) it reaches PHASE, for the interruption
stress test. The phases are reached through the functions the command calls, wrapped here (no
hook in the command itself): ``start`` (the scene is read), ``prepared`` (the model is built),
``chunk`` (a progress report), ``sink`` / ``close`` (a sink's hand-over / its close),
``simulated`` (the simulation returned), ``writing`` (before each file of the run folder)."""
from __future__ import annotations

import os
import signal
import sys

import mbsrail.outputs.sinks
import mbsrail.runs.driver
from mbsrail.commands import run as run_command
from mbsrail.core.process import exit_command

PHASE, _, NTH = sys.argv[1].partition(":")
SEEN: dict[str, int] = {}


def hit(phase: str) -> None:
    if phase != PHASE:
        return
    SEEN[phase] = SEEN.get(phase, 0) + 1
    if SEEN[phase] == int(NTH or 1):
        os.kill(os.getpid(), signal.SIGTERM)


def wrap(module, name, before=None, after=None, kwargs=None):
    real = getattr(module, name)

    def wrapped(*a, **kw):
        if before:
            hit(before)
        if kwargs:
            kw = kwargs(kw)
        out = real(*a, **kw)
        if after:
            hit(after)
        return out

    setattr(module, name, wrapped)


class HookedSink:
    def __init__(self, sink) -> None:
        self.sink = sink

    def write(self, t, channels) -> None:
        hit("sink")
        self.sink.write(t, channels)

    def close(self, summary) -> None:
        hit("close")
        self.sink.close(summary)


def chunk_progress(kw):
    progress = kw.get("progress")

    def p(t):
        hit("chunk")
        if progress is not None:
            progress(t)

    return dict(kw, progress=p)


def writing(kw):
    return dict(kw, on_file=lambda name: hit("writing"))


# wrapped where the command looks them up: the light ones it imports at its top, the ones that
# load the compiled model in their own modules (the command imports those after its input checks)
wrap(run_command, "load_scene", before="start")
wrap(mbsrail.runs.driver, "prepare", after="prepared")
wrap(mbsrail.runs.driver, "run_model", after="simulated", kwargs=chunk_progress)
wrap(run_command, "write_run", kwargs=writing)
wrap(run_command, "finish_run", kwargs=writing)
real_sinks = mbsrail.outputs.sinks.make_sinks
mbsrail.outputs.sinks.make_sinks = lambda *a, **kw: [HookedSink(s) for s in real_sinks(*a, **kw)]

if __name__ == "__main__":
    exit_command(run_command.main(sys.argv[2:]))
