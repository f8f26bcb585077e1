"""What ``sslviz live`` decides before capture starts: device, array, config, rate, format."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from sslviz.app.outputs import check_live_outputs
from sslviz.app.setup import LiveRequest, resolve_config
from sslviz.engine.budget import check_budget
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError, printable
from sslviz.files.presets import DEFAULT_PRESET, load_array
from sslviz.sources import device as dev

# 1.5 s at 44.1 kHz; PortAudio's blocks are usually 64-4096 samples.
MAX_BLOCK_SAMPLES = 65536


@dataclass(frozen=True)
class LiveSetup:
    """Everything decided before capture starts."""

    choice: dev.DeviceChoice
    geometry: ArrayGeometry
    config: EngineConfig
    request: LiveRequest


def resolve_live(request: LiveRequest) -> LiveSetup:
    """Device, array, rate and format (see the module docs of :mod:`sslviz.sources.device`)."""
    if request.rate_hz is not None and request.rate_hz <= 0:
        raise SslvizError(f"--rate must be a positive number of Hz, got {request.rate_hz}")
    if request.block_samples <= 0:
        raise SslvizError(
            f"--block must be a positive number of samples, got {request.block_samples}"
        )
    if request.block_samples > MAX_BLOCK_SAMPLES:
        # The ring holds at least 8 blocks: 10**8 samples reserved gigabytes, then the session
        # ended before its first block with exit 1 and no word why.
        raise SslvizError(
            f"--block {request.block_samples}: at most {MAX_BLOCK_SAMPLES} samples "
            "(the default is 256)"
        )
    if request.duration_s is not None and not request.duration_s > 0:
        raise SslvizError(
            f"--duration must be a positive number of seconds, got {request.duration_s}"
        )
    latency = dev.parse_latency(request.latency)
    # The user's own flags and files first: a typo is reported before any device search.
    flagged = load_array(request.engine.array) if request.engine.array else None
    config = resolve_config(request.engine, None)
    check_live_outputs(request)  # before any device is searched or file opened
    devices = dev.list_input_devices()
    if not devices:
        raise SslvizError("no audio input device found (is the array plugged in?)")
    pick = dev.pick_device(
        devices,
        request.device,
        flagged.name if flagged is not None else None,
        flagged.n_input_channels if flagged is not None else None,
    )
    device = pick.device
    if pick.auto:
        notice = (
            f"sslviz: no --device: picked {device.describe()}, whose name matches preset "
            f"{device.preset}"
        )
        print(printable(notice), file=sys.stderr)
    if flagged is not None:
        geometry = flagged
    elif pick.preset is not None:
        geometry = load_array(pick.preset)
    else:
        geometry = load_array(DEFAULT_PRESET)
        notice = (
            f"sslviz: no --array and {device.name!r} matches no preset: using {DEFAULT_PRESET} "
            f"(choose with --array; see sslviz presets)"
        )
        print(printable(notice), file=sys.stderr)
    check_budget(geometry, config)  # before the stream is opened
    channels = geometry.n_input_channels
    dev.check_channels(device, channels, geometry.name, devices)
    rate = request.rate_hz if request.rate_hz is not None else device.default_rate_hz
    choice = dev.DeviceChoice(
        device=device,
        preset=pick.preset,
        rate_hz=rate,
        channels=channels,
        dtype=dev.choose_format(device, channels, rate, devices),
        latency=latency,
    )
    return LiveSetup(choice=choice, geometry=geometry, config=config, request=request)
