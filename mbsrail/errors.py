"""The error hierarchy every command maps to its exit code (:mod:`mbsrail.commands.kit`).

Which exit code an error gives is stated here, by the class it derives from, never by where it
happens to be raised: an input error is an :class:`InputError` because it says the input is
wrong, not because it inherits from the scene's error. This module imports nothing, so every
layer (scene, profiles, output, analyses) can raise these.
"""
from __future__ import annotations

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130


class MbsrailError(Exception):
    """Base of mbsrail's own errors; ``exit_code`` is what a command exits with."""

    exit_code = EXIT_FAILED


class InputError(MbsrailError):
    """Invalid input (a file, a key, an option, an output folder): nothing was computed. The
    message names the key, file or option and what is accepted."""

    exit_code = EXIT_INPUT


class RunFailed(MbsrailError):
    """The work was valid but failed (diverged, no result, the output could not be written)."""

    exit_code = EXIT_FAILED


class Interrupted(MbsrailError):
    """Ctrl-C or SIGTERM: the command stops, keeping what was computed."""

    exit_code = EXIT_INTERRUPTED
