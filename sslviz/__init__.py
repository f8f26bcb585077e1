"""sslviz: probabilistic sound-source localization with every stage on Rerun timelines.

The engine (``geometry``, ``framing``, ``correlation``, ``bayes``, ``consistency``,
``localization``, ``engine``) is pure numpy. Sources (``sources``) and sinks (``sinks``) sit at
the edges; ``pipeline`` joins them for both ``sslviz replay`` and ``sslviz live``.
Conventions are in :mod:`sslviz.engine.geometry`.
"""

__version__ = "0.1.0"
