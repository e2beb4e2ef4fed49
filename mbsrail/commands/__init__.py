"""The command-line commands (``mbsrail run|study|design|stability|geometry|compare|crosscheck|replay``).

Every command is built from the kit (:mod:`.kit`): one parser for the common options, one map
from the error hierarchy (:mod:`mbsrail.errors`) to the exit codes, Ctrl-C/SIGTERM as a flag,
a locked and atomic output folder with ``summary.json`` last (:mod:`.folder`), up-front work
limits and a progress bar. Nothing below this package imports it.
"""
