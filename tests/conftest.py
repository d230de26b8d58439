import os
import signal

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

# A suite started in the background (``pytest &``, nohup, some CI runners) starts with SIGINT
# ignored, and every child it starts would inherit that: the Ctrl-C tests, which play a
# terminal's Ctrl-C, need the disposition a terminal's program has. A handler (not SIG_IGN)
# here also makes each exec'd child start with SIGINT at its default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# The compile notice depends on what the cache holds and how long a compile takes, so
# whether it appears in a test's stderr would depend on the tests before it: off for the
# suite (subprocesses inherit it); the tests of the notice itself turn it back on.
os.environ["ABSLAB_COMPILE_NOTICE"] = "0"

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
