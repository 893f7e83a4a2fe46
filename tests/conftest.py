"""Shared hypothesis settings: examples are cheap clouds, so run a fair number, no deadline."""

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("default")
