"""sslviz.errors: the shared exception and its one-line messages."""

from __future__ import annotations

from sslviz.errors import one_line


def test_one_line_collapses_whitespace_and_names_an_empty_exception() -> None:
    assert one_line(OSError("Error opening 'x.wav':\n  Format not recognised.  ")) == (
        "Error opening 'x.wav': Format not recognised."
    )
    assert one_line(ValueError()) == "ValueError"
