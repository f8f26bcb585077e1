"""Output paths (``--csv``, ``--save``), checked before anything is opened for writing.

An output must not be an input (the recording, its sidecar, ``--config``, ``--array``) nor
the other output; paths are compared with :func:`os.path.samefile` when both exist (through
symlinks, symlinked folders and hard links), else by resolved path. It must not be a folder,
and its folder must exist and take new files: the sinks write a temporary file there and
rename it onto the target (:mod:`sslviz.sinks.atomic`). Each problem is one
:class:`SslvizError` line naming the flag.

A reader that closes the pipe (``--csv /dev/stdout | head -1``) ends the command quietly:
:func:`quiet_on_closed_pipe`.
"""

from __future__ import annotations

import os
import secrets
import signal
import stat
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from sslviz.app.setup import EngineRequest, LiveRequest, Outputs, ReplayRequest
from sslviz.errors import SslvizError
from sslviz.files.presets import PRESETS_DIR
from sslviz.files.sidecar import sidecar_path

NULL = Path(os.devnull)
# Below this on the --save disk, Rerun can fail while still writing the blueprint and hang.
MIN_FREE_FOR_RRD_BYTES = 1 << 20
# As a Unix tool killed by SIGPIPE reports in a shell (128 + 13), but after cleaning up.
EXIT_CLOSED_PIPE = 128 + int(signal.SIGPIPE) if hasattr(signal, "SIGPIPE") else 141


@dataclass(frozen=True)
class Named:
    """A file path and what it is: ``the input recording``, or an output's flag ``--csv``."""

    path: Path
    what: str


def output_paths(outputs: Outputs) -> list[Named]:
    """The files ``--csv``, ``--tracks-csv`` and ``--save`` ask for."""
    named = []
    if outputs.csv is not None:
        named.append(Named(Path(outputs.csv), "--csv"))
    if outputs.tracks_csv is not None:
        named.append(Named(Path(outputs.tracks_csv), "--tracks-csv"))
    if outputs.rerun.save is not None:
        named.append(Named(Path(outputs.rerun.save), "--save"))
    return named


def engine_inputs(engine: EngineRequest) -> list[Named]:
    """``--config`` and the ``--array`` file (a path, or the preset file it names)."""
    named = []
    if engine.config_path is not None:
        named.append(Named(Path(engine.config_path), "the --config file"))
    if engine.array:
        for path in (Path(engine.array), PRESETS_DIR / f"{engine.array}.toml"):
            if path.exists():
                named.append(Named(path, "the --array file"))
    return named


def is_stdout(path: Path) -> bool:
    """``path`` is this process's standard output (``/dev/stdout``, or the file it goes to)."""
    try:
        return os.path.samestat(os.stat(path), os.fstat(1))
    except (OSError, ValueError):
        return False


def rerun_on_stdout(outputs: Outputs) -> bool:
    """The Rerun stream goes to standard output, where nothing else may be printed."""
    save = outputs.rerun.save
    return outputs.rerun.stdout or (save is not None and is_stdout(Path(save)))


def check_stdout_stream(outputs: Outputs) -> None:
    """``--stdout`` is Rerun's only sink (it ignores the others: an existing ``--save`` file
    was replaced by an empty one) and the only writer of standard output."""
    if not outputs.rerun.stdout:
        return
    others = [flag for flag, given in (("--save", outputs.rerun.save is not None),
              ("--connect", outputs.rerun.connect), ("--url", outputs.rerun.url is not None),
              ("--serve", outputs.rerun.serve)) if given]  # fmt: skip
    if others:
        raise SslvizError(
            f"--stdout streams the recording to standard output alone; Rerun would ignore "
            f"{' and '.join(others)}: give one or the other"
        )
    for out in output_paths(outputs):
        if is_stdout(out.path):
            raise SslvizError(f"{out.what} {out.path} is standard output, where --stdout streams")


def check_replay_outputs(request: ReplayRequest) -> None:
    """``sslviz replay``'s outputs against the recording, its sidecar and the engine files."""
    check_stdout_stream(request.outputs)
    if request.compare_stages and not request.outputs.to_rerun:
        # It adds Rerun entities only: with --csv alone it would be a flag that does nothing.
        raise SslvizError(
            "--compare-stages logs the stage runs to Rerun: add --save OUT.rrd (or --connect, "
            "--serve, --stdout); the CSVs hold the main run only"
        )
    inputs = [
        Named(Path(request.recording), "the input recording"),
        Named(sidecar_path(request.recording), "the recording's sidecar"),
        *engine_inputs(request.engine),
    ]
    check_outputs(output_paths(request.outputs), inputs)


def check_live_outputs(request: LiveRequest) -> None:
    """``sslviz live``'s outputs against the engine files."""
    check_stdout_stream(request.outputs)
    check_outputs(output_paths(request.outputs), engine_inputs(request.engine))
    if request.record_dir is not None:
        check_record_dir(Path(request.record_dir))


def check_record_dir(folder: Path) -> None:
    """``--record-dir`` is a folder that takes new files, or does not exist yet (it is made).

    Checked before the device opens: the recorder found out only after the banner, with
    ``[Errno 17] File exists`` for a file and libsndfile's ``System error`` for a read-only one.
    """
    where = f"--record-dir {folder}"
    existing = next((p for p in (folder, *folder.parents) if os.path.exists(p)), Path("."))
    if not os.path.isdir(existing):
        shown = "is not a folder" if existing == folder else f"is inside {existing}, a file"
        raise SslvizError(f"{where}: {shown} (the session's WAV and sidecar go in a folder)")
    probe = existing / f".sslviz-probe.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise SslvizError(f"{where}: cannot create files there ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def check_outputs(outputs: Sequence[Named], inputs: Sequence[Named]) -> None:
    """Raise :class:`SslvizError` unless each output can be written without touching an input,
    another output, or anything but the file it names."""
    # The shipped presets are inputs of every run that names one or falls back on the default,
    # whether or not this one reads them (``check REC --fix .../presets/triangle-20cm.toml``
    # with a sidecar rewrote sslviz's default array).
    presets = [Named(p, f"the shipped preset {p.stem}") for p in sorted(PRESETS_DIR.glob("*.toml"))]
    for k, out in enumerate(outputs):
        for other in [*inputs, *presets]:
            if same_file(out.path, other.path):
                raise SslvizError(f"{out.what} {out.path} is {other.what}; choose another path")
        for other in outputs[:k]:
            if same_file(out.path, other.path) and not _is_char_device(out.path):
                raise SslvizError(
                    f"{out.what} {out.path} is also the {other.what} output; choose another path"
                )
        check_writable(out)


def same_file(a: Path, b: Path) -> bool:
    """The same file: :func:`os.path.samefile` when both exist, else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return os.path.realpath(a) == os.path.realpath(b)


def check_writable(out: Named) -> None:
    """``out.path`` is a file (or a device, a FIFO) this process can write, or create."""
    where = f"{out.what} {out.path}"
    try:
        st = os.stat(out.path)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise SslvizError(f"{where}: {_not_a_folder(out.path)} is not a folder") from None
    except (OSError, ValueError) as exc:
        raise SslvizError(f"{where}: {getattr(exc, 'strerror', None) or exc}") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        name = {"--save": "out.rrd", "--json": "out.json", "--fix": "out.toml"}
        example = out.path / name.get(out.what, "out.csv")
        raise SslvizError(f"{where} is a folder; give a file path (e.g. {example})")
    if st is not None and not os.access(out.path, os.W_OK):
        raise SslvizError(f"{where}: the file is not writable")
    if st is not None and not stat.S_ISREG(st.st_mode):
        if out.what == "--save" and stat.S_ISCHR(st.st_mode) and not same_file(out.path, NULL):
            # A terminal, /dev/full: Rerun fails late and noisily; --stdout is the stream flag.
            raise SslvizError(f"{where} is a device; give a file path (or --stdout for a pipe)")
        return  # /dev/null, a FIFO, a pipe; or for --csv a terminal: written in place
    # Where the file will be: beside the target of a symlink, as the sinks write it.
    real = Path(os.path.realpath(out.path))
    folder = real.parent
    shown = out.path.parent if real == Path(os.path.abspath(out.path)) else folder
    if not folder.exists():
        raise SslvizError(f"{where}: folder {shown} does not exist")
    if not folder.is_dir():
        raise SslvizError(f"{where}: {shown} is not a folder")
    # The one sure test of "can create files here" (read-only mounts, /proc, permissions).
    probe = folder / f".{real.name}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except PermissionError as exc:
        if st is not None:
            return  # a writable file there: written in place (sslviz.sinks.atomic)
        raise SslvizError(f"{where}: cannot create files in {shown} ({exc.strerror})") from None
    except OSError as exc:
        raise SslvizError(f"{where}: cannot create files in {shown} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)
    if out.what == "--save":
        _check_free_space(where, folder, shown)


def _check_free_space(where: str, folder: Path, shown: Path) -> None:
    """Refuse a ``--save`` on a disk (nearly) full: when Rerun's file writer fails before its
    first write is done, Rerun waits for it forever, deaf to Ctrl+C and SIGTERM."""
    try:
        fs = os.statvfs(folder)
    except OSError:
        return  # not knowable here: Rerun's own errors remain
    free = fs.f_bavail * fs.f_frsize
    if free < MIN_FREE_FOR_RRD_BYTES:
        raise SslvizError(
            f"{where}: only {free >> 10} kB free on the disk of {shown}; a recording needs "
            f"more (at least {MIN_FREE_FOR_RRD_BYTES >> 20} MB): free some space or save elsewhere"
        )


def _not_a_folder(path: Path) -> Path:
    """The nearest ancestor of ``path`` that exists but is not a folder."""
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            return parent
    return path.parent


def _is_char_device(path: Path) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


def quiet_on_closed_pipe(run: Callable[[], int]) -> int:
    """``run()``, or :data:`EXIT_CLOSED_PIPE` without a word when a reader closed our pipe.

    The sinks have cleaned up by then (a temporary file removed). stdout is pointed at
    /dev/null so the interpreter's final flush of what is still buffered does not fail again,
    as the Python docs advise (signal module, "Note on SIGPIPE").
    """
    try:
        code = run()
        sys.stdout.flush()  # here, where a closed pipe is caught, not at the interpreter's exit
        return code
    except BrokenPipeError:
        try:
            fd = sys.stdout.fileno()
        except (AttributeError, OSError, ValueError):
            return EXIT_CLOSED_PIPE  # not a real descriptor (tests capture it): nothing to do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
        return EXIT_CLOSED_PIPE
