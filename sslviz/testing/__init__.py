"""Helpers for testing and benchmarking sslviz, as ``numpy.testing`` is for numpy.

:mod:`sslviz.testing.virtual_mic`: a virtual ALSA capture device fed from a FIFO, so that
``sslviz live`` runs its real PortAudio path without hardware. Nothing here is imported by the
rest of the package.
"""
