"""Kept for :mod:`mbsrail.model`, which imports these two names from here (the model package
is being rebuilt elsewhere, issue 18 item 1: it should import them from :mod:`mbsrail.profiles`;
then this file goes). The command is :mod:`mbsrail.commands.geometry`."""
from __future__ import annotations

from .profiles.conicity import AMPLITUDES_MM
from .profiles.geometry import default_cache

__all__ = ["AMPLITUDES_MM", "default_cache"]
