"""The ``mbsrail`` console script: ``mbsrail run|crosscheck|replay|study|geometry|stability|curving|compare|design|examples ...``
(each command in :mod:`mbsrail.commands`), and ``mbsrail --version``."""
from __future__ import annotations

import importlib
import inspect
import sys

from mbsrail.core.process import prepare_exit
from mbsrail.core.version import __version__
from mbsrail.errors import EXIT_INPUT

COMMANDS = {
    "run": ("mbsrail.commands.run", "run one scene and write its run folder"),
    "crosscheck": ("mbsrail.commands.crosscheck", "compare the Exudyn and reference engines on a scene"),
    "replay": ("mbsrail.commands.replay", "open a run's MCAP log in the rerun viewer"),
    "study": ("mbsrail.commands.study", "run a parameter study on Dask"),
    "geometry": ("mbsrail.commands.geometry", "wheel/rail contact-geometry table and equivalent conicity of a scene's profiles"),
    "compare": ("mbsrail.commands.compare", "frequency engine (tangent, statistical) vs the time-domain mean of N realisations"),
    "stability": ("mbsrail.commands.stability", "modes, root locus, linear and non-linear critical speed"),
    "curving": ("mbsrail.commands.curving", "quasi-static curving: the steady state over radii, speeds and cants"),
    "design": ("mbsrail.commands.design", "optimise, trade off or screen suspension designs on Dask"),
    "examples": ("mbsrail.commands.examples", "list the example scenes that ship with mbsrail, or copy them to a folder"),
    "explore": ("mbsrail.explore.cli", "interactive design explorer in the browser (127.0.0.1)"),
}


def main(argv: list[str] | None = None) -> int:
    from_command_line = argv is None
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--version":

        print(f"mbsrail {__version__}")
        return 0
    if not argv or argv[0] in {"-h", "--help"} or argv[0] not in COMMANDS:
        print("usage: mbsrail COMMAND [ARGS]   (mbsrail COMMAND --help for its options and an example; "
              "mbsrail --version)\n\ncommands:")
        for name, (_, text) in COMMANDS.items():
            print(f"  {name:<11} {text}")
        if argv and argv[0] not in {"-h", "--help"}:
            print(f"\nerror: unknown command '{argv[0]}'", file=sys.stderr)
            return EXIT_INPUT
        return 0
    module = importlib.import_module(COMMANDS[argv[0]][0])
    accepts_prog = "prog" in inspect.signature(module.main).parameters
    kwargs = {"prog": f"mbsrail {argv[0]}"} if accepts_prog else {}
    code = module.main(argv[1:], **kwargs)
    if from_command_line and hasattr(module, "exit_process"):  # e.g. the study's quick exit after Ctrl-C
        module.exit_process(code)
    if from_command_line:  # the console script's wrapper exits with the code next

        prepare_exit()
    return code


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
