"""Sub-window cross-correlation (paper eq. 5) and its mapping to a measurement likelihood.

:mod:`.plan` shares sub-windows between overlapping frames and places the lags in each inverse
FFT; :mod:`.spectra` loads, transforms and band-limits them; :mod:`.plain` (eq. 5) and
:mod:`.phat` (whitened) are the two weightings, :mod:`.onset` the optional onset weights and
:mod:`.interpolation` the fractional lag states; :mod:`.correlator` composes them.
:mod:`.likelihood` maps a correlation to the measurement likelihood.
"""

from sslviz.engine.correlation.correlator import SubwindowCorrelator
from sslviz.engine.correlation.likelihood import lag_states, likelihood_from_correlation

__all__ = ["SubwindowCorrelator", "lag_states", "likelihood_from_correlation"]
