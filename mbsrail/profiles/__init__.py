"""Wheel and rail profiles, wheel/rail contact geometry and equivalent conicity (issue 13).

Pure functions on numpy/scipy; no engine imports. See :mod:`.core` for the profile frame,
:mod:`.geometry` for the contact-geometry table, :mod:`.locate` for CONTACT's contact reference
location at a prescribed wheelset pose and :mod:`.conicity` for EN 15302.
"""
from mbsrail.profiles.core import Profile, ProfileError, incline, make_profile, rail_top_and_gauge_point
from mbsrail.profiles.readers import read_profile
from mbsrail.profiles.standard import rail_60e1, s1002, s1002_F

__all__ = [
    "Profile", "ProfileError", "incline", "make_profile", "rail_top_and_gauge_point",
    "read_profile", "rail_60e1", "s1002", "s1002_F",
]
