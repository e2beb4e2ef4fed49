"""Pure physics shared by both engines: no I/O, no hidden state, arrays and NamedTuples in and out."""
