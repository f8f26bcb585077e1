"""Opening a Rerun session: the recording stream the options ask for, and its main sink."""

from __future__ import annotations

import dataclasses
import os
import uuid
from collections.abc import Sequence
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from sslviz.analysis.evaluation import TruthFn
from sslviz.engine.config import EngineConfig
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError, one_line
from sslviz.sinks.atomic import ReplacedFile
from sslviz.sinks.rerun.blueprint import default_blueprint
from sslviz.sinks.rerun.options import RerunOptions, has_display
from sslviz.sinks.rerun.sink import RerunSink
from sslviz.sinks.rerun.truths import SourceTruth

# Rerun's default ports, passed explicitly so that the address printed is the one served.
GRPC_PORT = 9876
WEB_PORT = 9090


def make_recording(
    application_id: str = "sslviz",
    *,
    recording_id: str | None = None,
    recording_name: str | None = None,
    enabled: bool = True,
) -> rr.RecordingStream:
    """A fresh recording stream (not global) with only the sample-clock timelines.

    Attach sinks with ``rec.save(path, default_blueprint=...)``, ``rec.set_sinks(...)``,
    ``rec.spawn(...)`` or :func:`open_recording`.
    """
    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id or str(uuid.uuid4()),
        default_enabled=enabled,
    )
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    if recording_name and enabled:
        rec.send_recording_name(recording_name)
    return rec


def open_recording(
    options: RerunOptions,
    blueprint: rrb.BlueprintLike | None = None,
    *,
    recording_name: str | None = None,
    application_id: str = "sslviz",
    write_footer: bool = True,
) -> rr.RecordingStream:
    """A recording with the sinks ``options`` ask for (the flags of ``add_rerun_args``).

    ``write_footer=False`` saves ``save`` files without the RRD footer (manifest): the file
    sink otherwise keeps per-chunk metadata in memory until the end, which grows without
    bound in a live session (measured ~1-2 MB per second of audio with 6 pairs). Such a file
    still loads; ``rerun rrd optimize`` rewrites it with a footer.

    ``save`` / ``connect`` / ``url`` / ``serve`` may be combined; ``stdout`` pipes the
    stream to a viewer (alone). ``headless`` without any other sink logs nothing. With no
    flag a native viewer is spawned, or, without a display, :class:`SslvizError` says to use
    ``--save`` (the CLI turns it into exit status 2) instead of hanging.
    """
    if options.stdout:
        rec = make_recording(application_id, recording_name=recording_name)
        rec.stdout(default_blueprint=blueprint)
        return rec
    if serves(options):
        _check_port_free(GRPC_PORT)  # before any sink opens a file
    sinks: list[rr.FileSink | rr.GrpcSink | rr.GrpcServerSink] = []
    if options.save:
        sinks.append(rr.FileSink(str(options.save), write_footer=write_footer))
    if options.connect or options.url is not None:
        sinks.append(rr.GrpcSink(options.url))
    server = None
    if serves(options):
        server = rr.GrpcServerSink(port=GRPC_PORT)
        sinks.append(server)
    if sinks:
        rec = make_recording(application_id, recording_name=recording_name)
        try:
            rec.set_sinks(*sinks, default_blueprint=blueprint)
        except RuntimeError as exc:  # the file cannot be created or written, a bad --url
            where = f" (--save {options.save})" if options.save else ""
            raise SslvizError(f"Rerun could not start{where}: {one_line(exc)}") from None
        if server is not None and not options.headless:
            try:
                rr.serve_web_viewer(web_port=WEB_PORT, open_browser=True, connect_to=server.uri)
            except RuntimeError as exc:  # its port is taken
                raise SslvizError(
                    f"--serve: the web viewer cannot start: {one_line(exc)}"
                ) from None
        return rec
    if options.headless:
        return make_recording(application_id, enabled=False)
    if not has_display():
        raise SslvizError("no display; use --save out.rrd (or --connect, --serve)")
    rec = make_recording(application_id, recording_name=recording_name)
    rec.spawn(default_blueprint=blueprint)
    return rec


def serves(options: RerunOptions) -> bool:
    """True when ``options`` host a gRPC server (``--serve``; ``--stdout`` overrides it)."""
    return options.serve and not options.stdout


def _check_port_free(port: int) -> None:
    """Refuse a taken port now: Rerun's server would only log an error from its thread and
    drop every message (the data would go nowhere, the address printed would be wrong)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # As Rerun's listener binds: a port left in TIME_WAIT is free, a listening one is not.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("0.0.0.0", port))  # where Rerun's server listens (all interfaces)
        except OSError as exc:
            raise SslvizError(
                f"--serve: port {port} is taken ({exc.strerror}); another sslviz or Rerun "
                "is serving: stop it, or push to it with --connect"
            ) from None


class SavedRrd:
    """A replay's ``--save``: Rerun's FileSink writes a temporary file beside the target, and
    :meth:`commit` renames it onto the target once the recording is flushed and the file closed,
    so a failed or interrupted replay never leaves half a file where an old one stood.

    Live sessions do not use it: their .rrd must be readable while the session runs (a viewer
    follows it), so live writes the target in place (see :func:`open_session`).
    ``options``: the options to open the session with (``save`` is the temporary file).
    """

    def __init__(self, options: RerunOptions) -> None:
        self.options = options
        self._file: ReplacedFile | None = None
        if options.save is not None:
            self._file = ReplacedFile(options.save)
            self._file.release()  # Rerun opens it by name
            self.options = dataclasses.replace(options, save=self._file.write_path)

    def commit(self, rec: rr.RecordingStream) -> None:
        """Flush ``rec`` and close its file sink (RRD footer written), then rename.

        Only the file is closed: a ``--serve`` server and a ``--connect`` stream stay up (the
        replay keeps serving after the file is in place).
        """
        if self._file is None:
            return
        try:
            rec.flush()
            # Leaving a recording's context finalizes its file-like sinks only, streaming
            # sinks left intact (Rerun's documented RecordingStream behaviour).
            with rec:
                pass
        except RuntimeError as exc:
            self._file.discard()
            raise SslvizError(f"{self._file.path}: cannot write ({one_line(exc)})") from None
        if not self._file.in_place and not _ends_with_footer(self._file.write_path):
            # Rerun only logs a failed last write (a disk that filled up) and raises nothing.
            self._file.discard()
            raise SslvizError(
                f"{self._file.path}: cannot write (the file came out incomplete: is the disk full?)"
            )
        self._file.commit()

    def discard(self) -> None:
        """Remove the temporary file (Rerun may still hold it open: the rest goes nowhere)."""
        if self._file is not None:
            self._file.discard()


# How a complete RRD file ends: the footer's frame, its magic, then 4 bytes (rerun-sdk 0.41).
RRD_FOOTER_MAGIC = b"RRF2FOOT"


def _ends_with_footer(path: Path) -> bool:
    """``path`` ends as an RRD file written to its end does (a truncated one does not)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(size - 12, 0))
            tail = f.read()
    except OSError:
        return False
    return tail[:8] == RRD_FOOTER_MAGIC


def open_session(
    options: RerunOptions,
    geometry: ArrayGeometry,
    config: EngineConfig,
    *,
    recording_name: str,
    source_path: str | None = None,
    truth: TruthFn | None = None,
    sources: Sequence[SourceTruth] = (),
    stage_variants: Sequence[str] = (),
    live: bool = False,
    live_heatmap_every: int | None = None,
    buffer_frames: int = 0,
    hold_batches: int = 1,
) -> tuple[rr.RecordingStream, RerunSink]:
    """The recording ``options`` ask for (default blueprint) and its main sink, statics logged.

    Shared by replay and live so both honour ``--save --connect --url --serve --headless
    --stdout`` the same way. ``live``: the blueprint gets the Live tab and ``save`` writes
    no RRD footer (its per-chunk metadata would grow in memory for the whole session).
    ``save`` is written where it says: replay passes the options of a :class:`SavedRrd`
    (a temporary file, renamed at the end); live writes the target in place, readable while
    the session runs.
    ``stage_variants``: prefixes of the variant sinks the caller adds (the comparison tab).
    ``sources``: every source of a sidecar with several (:class:`RerunSink`).
    """
    blueprint = default_blueprint(
        geometry,
        with_truth=truth is not None,
        stage_variants=list(stage_variants),
        with_tracker=config.tracker,
        live=live,
    )
    rec = open_recording(options, blueprint, recording_name=recording_name, write_footer=not live)
    sink = RerunSink(
        rec,
        geometry,
        config,
        truth=truth,
        sources=sources,
        source_path=source_path,
        live_heatmap_every=live_heatmap_every,
        buffer_frames=buffer_frames,
        hold_batches=hold_batches,
    )
    sink.log_static()
    return rec, sink


def serve_hint(headless: bool) -> str:
    """Where ``--serve`` serves: its gRPC address and, without ``headless``, the web viewer's
    URL, as a viewer on another machine reaches them (this host's name)."""
    import socket
    from urllib.parse import quote

    host = socket.gethostname() or "THIS-HOST"
    grpc = f"rerun+http://{host}:{GRPC_PORT}/proxy"
    hint = f"sslviz: serving Rerun on all interfaces; viewer: rerun --connect {grpc}"
    if not headless:
        hint += f" ; browser: http://{host}:{WEB_PORT}/?url={quote(grpc, safe='')}"
    return hint
