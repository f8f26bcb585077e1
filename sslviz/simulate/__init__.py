"""Simulated rooms for tests, benchmarks and the demo recordings.

Speech comes from the ``espeak-ng`` command line (:mod:`.phrases`); rooms come from
pyroomacoustics (an optional ``[test]`` extra, imported lazily; :mod:`.rendering`). Conventions
are those of :mod:`sslviz.engine.geometry`: mic positions ``(n_mics, 3)`` metres, x forward,
y left, z up, azimuth 0 deg = +x, counter-clockwise positive; audio is
``(n_samples, n_channels)``.

Modules, one step each: :mod:`.placement` (room, array, source and noise positions),
:mod:`.layouts` (random rooms and array poses where robots stand: against a wall, in a corner,
at a yaw; talker tracks that stay in the room), :mod:`.rendering` (the shoebox, its RIRs, the
speech image of a static or moving source), :mod:`.noise` (white, pink, babble, fan, TV,
diffuse), :mod:`.snr` (scaling), :mod:`.phrases` (speech and its activity mask), :mod:`.room`
(:func:`simulate`, their composition) and :mod:`.scenarios` (seeded, cached rooms for tests and
benchmarks).
"""

from sslviz.simulate.noise import NOISE_KINDS, SENSOR_NOISE_DB, NoiseKind
from sslviz.simulate.phrases import (
    ACTIVITY_FRAME,
    ACTIVITY_HOP,
    ACTIVITY_THRESHOLD_DB,
    PHRASES,
    VOICES,
    Phrase,
    activity_mask,
    phrase_schedule,
    speech,
    speech_phrases,
)
from sslviz.simulate.placement import NOISE_MIN_DISTANCE_M, SOURCE_MARGIN_M, AzimuthSpec
from sslviz.simulate.rendering import MAX_ORDER_CAP
from sslviz.simulate.room import SimResult, simulate

__all__ = [
    "ACTIVITY_FRAME",
    "ACTIVITY_HOP",
    "ACTIVITY_THRESHOLD_DB",
    "MAX_ORDER_CAP",
    "NOISE_KINDS",
    "NOISE_MIN_DISTANCE_M",
    "PHRASES",
    "SENSOR_NOISE_DB",
    "SOURCE_MARGIN_M",
    "VOICES",
    "AzimuthSpec",
    "NoiseKind",
    "Phrase",
    "SimResult",
    "activity_mask",
    "phrase_schedule",
    "simulate",
    "speech",
    "speech_phrases",
]
