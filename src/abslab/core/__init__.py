"""The compiled core: plants, friction curves, roads, sensors, estimator, controllers, the loop.

Nothing here imports a workflow, an interop or a reporting module.  The modules, from the
bottom: ``kinds``, ``params``, ``provenance``, ``_jit``, ``result``, ``metrics`` (layer 0);
``friction``, ``fuzzy``, ``learning``, ``roads``, ``estimator`` (1); ``plants``, ``sensors``
(2); ``controllers`` (3); ``loop`` (the closed loop, ``abslab.simulate``) and ``stepping``
(the loop opened at the controller).  See ``docs/architecture.md``.
"""
