"""abslab: antilock-braking (wheel-slip) control toolkit.

The public API: plants, friction curves and roads, controllers, the closed-loop simulator, its
result, scenarios and metrics.

Every name of the API is imported from its module on first use (``lazy_loader`` reads them
from ``__init__.pyi``, which type checkers read too), so that ``import abslab`` and the
command line's first lines cost milliseconds, not the two seconds of NumPy, SciPy, pandas
and Numba: a Ctrl-C while those load printed an import's traceback.  ``EAGER_IMPORT=1``
imports everything at once.
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
