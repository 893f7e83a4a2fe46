"""Shared hypothesis settings: examples are cheap clouds, so run a fair number, no deadline.

Locally every run draws new examples (to find new failures); CI sets HYPOTHESIS_PROFILE=ci,
which draws a fixed set, so that a submission does not pass or fail by the luck of the draw.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
