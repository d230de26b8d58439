import os

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

settings.register_profile(
    "ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("dev", max_examples=10, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(autouse=True)
def _surfaces_and_curves_restored():
    """Surfaces and curve kinds a test registers (a docs page, say) are removed after it."""
    from abslab.core.friction import CURVES, unregister_curve
    from abslab.core.roads import SURFACES

    surfaces, curves = dict(SURFACES), dict(CURVES)
    yield
    for name in set(SURFACES) - set(surfaces):
        del SURFACES[name]
    SURFACES.update(surfaces)
    for kind in set(CURVES) - set(curves):
        unregister_curve(CURVES[kind].model)
