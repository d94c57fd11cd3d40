"""Test-wide settings: property tests draw the same examples on every run.

Hypothesis normally draws fresh random examples each run; derandomised, a
green run on one machine stays green on CI (a failure found while developing
is kept as an explicit test instead).
"""

from hypothesis import settings

settings.register_profile("apfnav", derandomize=True, database=None, deadline=None)
settings.load_profile("apfnav")
