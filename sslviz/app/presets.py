"""``sslviz presets``: the arrays shipped with sslviz."""

from __future__ import annotations

from sslviz.files.presets import list_presets, load_array


def print_presets() -> int:
    """One line per preset: name, mics, channels, the first line of its description."""
    for name in list_presets():
        geometry = load_array(name)
        about = geometry.description.splitlines()[0] if geometry.description else ""
        print(f"{name:20s} {geometry.n_mics} mics, {geometry.n_input_channels} channels  {about}")
    return 0
