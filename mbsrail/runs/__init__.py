"""One run without the command line: scene -> model -> engine -> :class:`~.handle.Run` with its
summary (:mod:`.driver`), and the frequency engine's run (:mod:`.frequency_run`)."""
