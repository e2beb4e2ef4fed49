"""mbsrail: lateral dynamics and ride quality of railway vehicles (Dumitriu's 21-DOF model)."""

__version__ = "0.1.0"
