"""Audio input devices through sounddevice/PortAudio: listing them and choosing one.

This is the only module that imports ``sounddevice``, and only inside functions, so that
``sslviz replay`` works on machines without PortAudio. Every failure at this edge (no
PortAudio, unknown device, a channel count or rate the device cannot give) is a one-line
:class:`SslvizError` that names the devices that would work. The capture ring is in
:mod:`sslviz.sources.capture`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

from sslviz.errors import SslvizError, one_line, printable
from sslviz.sources.quiet import quiet_stderr

# Device-name fragments (lower case) -> the preset of that array. The first match wins, so
# longer, more specific fragments come first.
DEVICE_PRESETS: tuple[tuple[str, str], ...] = (
    ("respeaker", "respeaker-usb-v2"),  # "ReSpeaker 4 Mic Array (UAC1.0)"
    ("uma-8", "minidsp-uma8"),  # "miniDSP UMA-8 ..." / "UMA-8 ..."
    ("uma8", "minidsp-uma8"),
    ("minidsp", "minidsp-uma8"),
    ("seeed8micvoicec", "respeaker-6mic"),  # ALSA card of the ReSpeaker 6-Mic HAT driver
)

# Rates probed to tell the user what a device can do when the asked rate fails.
COMMON_RATES_HZ: tuple[int, ...] = (8000, 11025, 16000, 22050, 32000, 44100, 48000, 96000)

# PortAudio's suggested input latency: a driver buffer, tens of ms for "high".
MAX_LATENCY_S = 1.0
INSTALL_HINT = "install it (Debian/Ubuntu: apt-get install libportaudio2)"


# --------------------------------------------------------------------------------------------
# PortAudio access


def import_sounddevice() -> ModuleType:
    """The ``sounddevice`` module (PortAudio initialized), or a one-line SslvizError."""
    try:
        with quiet_stderr():
            import sounddevice as sd
    except (OSError, ImportError) as exc:  # OSError: "PortAudio library not found"
        raise SslvizError(
            f"live audio needs PortAudio, which is not available ({one_line(exc)}); {INSTALL_HINT}"
        ) from None
    return sd


@dataclass(frozen=True)
class InputDevice:
    """One PortAudio device that can capture: ``max_channels`` inputs, ``default_rate_hz``."""

    index: int
    name: str
    hostapi: str
    max_channels: int
    default_rate_hz: int
    is_default: bool = False

    @property
    def preset(self) -> str | None:
        """The array preset this device's name suggests (see :data:`DEVICE_PRESETS`)."""
        return preset_for_name(self.name)

    def describe(self) -> str:
        """e.g. ``3 'ReSpeaker 4 Mic Array' (6 ch, 16000 Hz)``."""
        return f"{self.index} {self.name!r} ({self.max_channels} ch, {self.default_rate_hz} Hz)"


def preset_for_name(name: str) -> str | None:
    low = name.lower()
    for fragment, preset in DEVICE_PRESETS:
        if fragment in low:
            return preset
    return None


def list_input_devices() -> list[InputDevice]:
    """Every device with at least one input channel, in PortAudio's order."""
    sd = import_sounddevice()
    try:
        with quiet_stderr():
            devices = sd.query_devices()
            hostapis = sd.query_hostapis()
            default_in = sd.default.device[0]
    except sd.PortAudioError as exc:
        raise SslvizError(f"cannot list audio devices: {one_line(exc)}") from None
    if default_in is None or default_in < 0:
        default_in = next(
            (h["default_input_device"] for h in hostapis if h["default_input_device"] >= 0), -1
        )
    out = []
    for d in devices:
        if int(d["max_input_channels"]) <= 0:
            continue
        out.append(
            InputDevice(
                index=int(d["index"]),
                name=str(d["name"]),
                hostapi=str(hostapis[d["hostapi"]]["name"]),
                max_channels=int(d["max_input_channels"]),
                default_rate_hz=int(round(float(d["default_samplerate"]))),
                is_default=int(d["index"]) == int(default_in),
            )
        )
    return out


def print_devices() -> int:
    """``sslviz devices``: the input devices, their channel counts, rates and matching preset."""
    devices = list_input_devices()
    if not devices:
        print("no audio input devices found (is the array plugged in?)")
        return 0
    print(f"{'':2}{'id':>3}  {'ch':>4}  {'rate Hz':>7}  {'host':6}  name  [preset]")
    for d in devices:
        mark = "*" if d.is_default else " "
        preset = f"  [{d.preset}]" if d.preset else ""
        print(
            f"{mark:2}{d.index:>3}  {d.max_channels:>4}  {d.default_rate_hz:>7}  "
            f"{printable(d.hostapi[:6]):6}  {printable(d.name)}{preset}"
        )
    print("* default input; [preset] the array sslviz live picks for it without --array")
    return 0


# --------------------------------------------------------------------------------------------
# Choosing the device, the array, the rate and the sample format


@dataclass(frozen=True)
class DeviceChoice:
    """What ``sslviz live`` captures: ``channels`` at ``rate_hz`` as ``dtype`` from ``device``."""

    device: InputDevice
    preset: str | None  # the preset the device name picked (None: --array or the default)
    rate_hz: int
    channels: int
    dtype: str  # "int16" or "float32"
    latency: str | float = "high"  # PortAudio suggested input latency: "low", "high" or seconds


def parse_latency(text: str | float | None) -> str | float:
    """``low``/``high`` or a positive number of seconds (the --latency flag)."""
    if text is None:
        return "high"
    if isinstance(text, int | float):
        value = float(text)
    elif str(text).strip().lower() in ("low", "high"):
        return str(text).strip().lower()
    else:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise SslvizError(f"--latency must be low, high or a positive number of seconds: {text!r}")
    if value > MAX_LATENCY_S:
        # ALSA took --latency 1000 and the process died of SIGSEGV when the stream closed.
        raise SslvizError(
            f"--latency {text}: at most {MAX_LATENCY_S:g} s (a driver buffer; 'high' is "
            "the device's own choice for robust capture)"
        )
    return value


def _list_text(devices: list[InputDevice]) -> str:
    return ", ".join(d.describe() for d in devices) if devices else "none"


def find_device(spec: str, devices: list[InputDevice], need_channels: int | None) -> InputDevice:
    """The device ``spec`` names: an index, or a case-insensitive part of its name.

    Among several name matches, the first one with enough channels wins (an exact name first).
    """
    spec = spec.strip()
    fits = [d for d in devices if need_channels is None or d.max_channels >= need_channels]
    hint = "input devices" if need_channels is None else f"devices with >= {need_channels} ch"
    if spec.lstrip("-").isdigit():
        index = int(spec)
        for d in devices:
            if d.index == index:
                return d
        raise SslvizError(
            f"no input device with index {index}; {hint}: {_list_text(fits)} (see sslviz devices)"
        )
    low = spec.lower()
    matches = [d for d in devices if low in d.name.lower()]
    if not matches:
        raise SslvizError(
            f"no input device matches {spec!r}; {hint}: {_list_text(fits)} (see sslviz devices)"
        )
    exact = [d for d in matches if d.name.lower() == low]
    ranked = exact + [d for d in matches if d not in exact]
    if need_channels is not None:
        ranked = [d for d in ranked if d.max_channels >= need_channels] + [
            d for d in ranked if d.max_channels < need_channels
        ]
    return ranked[0]


def auto_device(devices: list[InputDevice], array_name: str | None) -> InputDevice | None:
    """Without --device: a device whose name suggests a preset (that of --array if given)."""
    for d in devices:
        if d.preset is not None and (array_name is None or d.preset == array_name):
            return d
    return None


def default_device(devices: list[InputDevice]) -> InputDevice:
    if not devices:
        raise SslvizError("no audio input device found (is the array plugged in?)")
    return next((d for d in devices if d.is_default), devices[0])


@dataclass(frozen=True)
class DevicePick:
    """The device to open; ``preset``: the array its name suggests, when that decides the array;
    ``auto``: picked by that name without ``--device``."""

    device: InputDevice
    preset: str | None
    auto: bool = False


def pick_device(
    devices: list[InputDevice], spec: str | None, array_name: str | None, need_channels: int | None
) -> DevicePick:
    """The device ``spec`` names, else one whose name matches a preset, else the default.

    ``array_name``/``need_channels``: the array given with --array (None: the device's preset,
    if any, decides the array).
    """
    if spec is not None:
        device = find_device(spec, devices, need_channels)
        return DevicePick(device, device.preset if array_name is None else None)
    found = auto_device(devices, array_name)
    if found is not None:
        return DevicePick(found, found.preset if array_name is None else None, auto=True)
    return DevicePick(default_device(devices), None)


def check_channels(device: InputDevice, need: int, array: str, devices: list[InputDevice]) -> None:
    """One-line error when ``device`` has fewer than ``need`` input channels."""
    if device.max_channels >= need:
        return
    fits = [d for d in devices if d.max_channels >= need]
    raise SslvizError(
        f"device {device.describe()} has {device.max_channels} input channel(s) but array "
        f"{array!r} needs {need}; devices with >= {need} ch: {_list_text(fits)}"
    )


def _settings_ok(sd: ModuleType, index: int, channels: int, dtype: str, rate: int) -> str | None:
    """None if PortAudio accepts the settings, else its one-line reason."""
    try:
        with quiet_stderr():
            sd.check_input_settings(
                device=index, channels=channels, dtype=dtype, samplerate=float(rate)
            )
    except (sd.PortAudioError, ValueError) as exc:
        return one_line(exc)
    return None


def choose_format(
    device: InputDevice, channels: int, rate_hz: int, devices: list[InputDevice]
) -> str:
    """The sample format to capture (int16, else float32) at ``rate_hz``, or a one-line error.

    A failure names the rates this device does accept (of :data:`COMMON_RATES_HZ`) and the
    devices that accept ``channels`` at ``rate_hz``.
    """
    sd = import_sounddevice()
    reasons = []
    for dtype in ("int16", "float32"):
        reason = _settings_ok(sd, device.index, channels, dtype, rate_hz)
        if reason is None:
            return dtype
        reasons.append(reason)
    reason = reasons[0]
    if "channel" in reason.lower():
        fits = [
            d
            for d in devices
            if d.index != device.index
            and _settings_ok(sd, d.index, channels, "int16", rate_hz) is None
        ]
        raise SslvizError(
            f"device {device.describe()} cannot capture {channels} channels ({reason}); "
            f"devices that can at {rate_hz} Hz: {_list_text(fits)}"
        )
    rates = [
        r
        for r in COMMON_RATES_HZ
        if any(_settings_ok(sd, device.index, channels, t, r) is None for t in ("int16", "float32"))
    ]
    others = [
        d
        for d in devices
        if d.index != device.index
        and d.max_channels >= channels
        and _settings_ok(sd, d.index, channels, "int16", rate_hz) is None
    ]
    can = ", ".join(str(r) for r in rates) + " Hz" if rates else "none of the common rates"
    raise SslvizError(
        f"device {device.describe()} cannot capture {channels} ch at {rate_hz} Hz ({reason}); "
        f"it can do {can} (use --rate); other devices that can do {rate_hz} Hz: "
        f"{_list_text(others)}"
    )
