"""Files a run leaves: the run folder (:mod:`.output`), the typed summary, PNG figures, the sinks
that stream samples to the MCAP log and the live viewer, and the example scenes that ship."""
