"""The ``sslviz`` command: argparse and dispatch. Flags become typed requests here and go no
further; :mod:`sslviz.app` does the work."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

from sslviz import __version__
from sslviz.engine.config import MODES, STAGES
from sslviz.errors import SslvizError, printable
from sslviz.files.presets import DEFAULT_PRESET
from sslviz.sinks.rerun.options import RerunOptions, add_rerun_args

# The parser needs only the constants above. Each command imports what it runs in _dispatch,
# and the request records below are built there: app.check alone brought the whole engine and
# scipy.fft (0.6-0.8 s) into ``sslviz --help``, ``presets`` and ``view``.
if TYPE_CHECKING:
    from sslviz.app.check import CheckRequest
    from sslviz.app.setup import EngineRequest, LiveRequest, Outputs, ReplayRequest


class OneLineParser(argparse.ArgumentParser):
    """argparse, with its errors as every other sslviz error: one line on stderr, exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"sslviz: error: {printable(message)} (see {self.prog} --help)\n")


def _nonempty(text: str) -> str:
    """A flag's text, refused when empty: ``--array ""`` ran as no flag at all."""
    if not text:
        raise argparse.ArgumentTypeError("empty value")
    return text


def _path(text: str) -> Path:
    """A path flag: ``Path("")`` is ``.``, so an empty one read as the current folder."""
    return Path(_nonempty(text))


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="sslviz",
        description="Probabilistic sound-source localization with every stage on Rerun.",
    )
    parser.add_argument("--version", action="version", version=f"sslviz {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )

    replay = sub.add_parser("replay", help="localize a recording (WAV + optional sidecar TOML)")
    replay.add_argument("recording", type=_path, help="the recording, NAME.wav")
    _add_engine_args(replay)
    replay.add_argument("--csv", type=_path, metavar="OUT.csv", help="write one row per frame")
    _add_tracks_csv_arg(replay)
    replay.add_argument(
        "--compare-stages",
        action="store_true",
        help="also log runs with stages switched off (xcorr, bayes, full) side by side",
    )
    replay.add_argument("--quiet", action="store_true", help="print only the summary")
    _add_rerun_args(replay)

    live = sub.add_parser("live", help="localize a USB mic array live, recording as it goes")
    live.add_argument("--device", type=_nonempty, help="input device: index or part of its name")
    _add_engine_args(live)
    live.add_argument("--rate", type=int, help="capture rate in Hz (default: the device's own)")
    live.add_argument("--duration", type=float, metavar="SECONDS", help="stop after this long")
    live.add_argument("--record-dir", type=_path, default=Path("recordings"))
    live.add_argument("--no-record", action="store_true", help="do not write the session WAV")
    live.add_argument("--csv", type=_path, metavar="OUT.csv", help="write one row per frame")
    _add_tracks_csv_arg(live)
    live.add_argument("--block", type=int, default=256, help="capture block, samples")
    live.add_argument(
        "--no-check",
        action="store_true",
        help="do not run the per-channel checks and delay_limit as it captures",
    )
    live.add_argument(
        "--latency",
        default="high",
        metavar="low|high|SECONDS",
        help="PortAudio input latency (driver buffer): low, high (default, most robust) or seconds",
    )
    _add_rerun_args(live)

    check = sub.add_parser(
        "check", help="say what is wrong with the array, its channels or the recording"
    )
    check.add_argument("recording", type=_path, help="the recording, NAME.wav")
    check.add_argument(
        "--array",
        type=_nonempty,
        metavar="FILE|PRESET",
        help=f"array file or preset name (default: the sidecar, else {DEFAULT_PRESET})",
    )
    check.add_argument(
        "--truth",
        type=float,
        metavar="AZ",
        help="the talker's azimuth, deg (default: the sidecar's [truth]); "
        "needed to tell the front and a mirror image",
    )
    check.add_argument("--json", type=_path, metavar="OUT.json", help="write the problems as JSON")
    check.add_argument(
        "--fix", type=_path, metavar="OUT.toml", help="write the corrected array file"
    )
    check.add_argument("--quiet", action="store_true", help="no banner line")
    check.add_argument(
        "--save", type=_path, metavar="check.rrd", help="write a Rerun recording of the check"
    )

    sub.add_parser("devices", help="list audio input devices")
    sub.add_parser("presets", help="list the array presets shipped with sslviz")
    view = sub.add_parser("view", help="open a saved .rrd in the Rerun viewer")
    view.add_argument("rrd", type=_path)
    return parser


def _add_engine_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--array",
        type=_nonempty,
        metavar="FILE|PRESET",
        help=f"array file or preset name (default: the sidecar, else {DEFAULT_PRESET})",
    )
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="best",
        help="paper: the method exactly as published; best (default): with the steps in the README",
    )
    parser.add_argument(
        "--stages",
        choices=STAGES,
        help="xcorr: raw cross-correlation; bayes: + Bayes filter; full: + post-filter "
        "(default: full, or as the config says)",
    )
    parser.add_argument("--config", type=_path, metavar="FILE", help="TOML with an [engine] table")
    parser.add_argument(
        "--sources",
        type=int,
        metavar="K",
        help="track up to K simultaneous sources, 1-4 (default: 1, or as the config says)",
    )


def _add_tracks_csv_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tracks-csv",
        type=_path,
        metavar="OUT.csv",
        help="write one row per frame and track (id, azimuth, confidence, state)",
    )


def _add_rerun_args(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("Rerun (as Rerun's own tools)")
    add_rerun_args(group)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "save", None) == "":  # Rerun's own flag (a str): "" was no --save at all
        parser.error("argument --save: empty value")
    # live has its own clean stop (app/stop.py); the others' temporary outputs must go too.
    saved = _raise_on_termination() if args.command in ("replay", "check") else {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return _dispatch(args)
    except SslvizError as exc:
        print(f"sslviz: error: {printable(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sslviz: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"sslviz: {signal.Signals(exc.signum).name}: stopped", file=sys.stderr)
        return 128 + exc.signum
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised where the program is, as SIGINT raises KeyboardInterrupt: the
    default action kills at once and left the outputs' temporary files behind."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(signum)


def _raise_on_termination() -> dict[int, Any]:
    """Install :func:`_terminate` for SIGTERM and SIGHUP; the handlers it replaced."""
    saved: dict[int, Any] = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        with contextlib.suppress(ValueError):  # not the main thread: left as it is
            saved[sig] = signal.signal(sig, _terminate)
    return saved


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "replay":
        from sslviz.app.memory import keep_freed_memory
        from sslviz.app.replay import run_replay

        keep_freed_memory()
        return run_replay(replay_request(args))
    if args.command == "live":
        from sslviz.app.live import run_live

        # Live .rrd files are written without Rerun's footer on purpose (memory stays flat; the
        # summary says so), so its WARN about it would read like a fault. Rerun reads RUST_LOG
        # once, when first imported; "warn" is its own default for everything else.
        os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
        return run_live(live_request(args))
    if args.command == "check":
        from sslviz.app.check import run_check

        return run_check(check_request(args))
    if args.command == "devices":
        from sslviz.app.outputs import quiet_on_closed_pipe
        from sslviz.sources.device import print_devices

        return quiet_on_closed_pipe(print_devices)
    if args.command == "presets":
        from sslviz.app.outputs import quiet_on_closed_pipe
        from sslviz.app.presets import print_presets

        return quiet_on_closed_pipe(print_presets)
    if args.command == "view":
        from sslviz.app.view import view

        return view(args.rrd)
    raise SslvizError(f"unknown command {args.command!r}")


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    print(f"sslviz: warning: {printable(str(message))}", file=sys.stderr)


def engine_request(args: argparse.Namespace) -> EngineRequest:
    from sslviz.app.setup import EngineRequest

    return EngineRequest(
        array=args.array,
        mode=args.mode,
        stages=args.stages,
        config_path=args.config,
        sources=args.sources,
    )


def outputs(args: argparse.Namespace) -> Outputs:
    from sslviz.app.setup import Outputs

    rerun = RerunOptions(
        save=Path(args.save) if args.save else None,
        connect=args.connect,
        url=args.url,
        serve=args.serve,
        headless=args.headless,
        stdout=args.stdout,
    )
    return Outputs(csv=args.csv, rerun=rerun, tracks_csv=args.tracks_csv)


def replay_request(args: argparse.Namespace) -> ReplayRequest:
    from sslviz.app.setup import ReplayRequest

    return ReplayRequest(
        recording=args.recording,
        engine=engine_request(args),
        outputs=outputs(args),
        compare_stages=args.compare_stages,
        quiet=args.quiet,
    )


def check_request(args: argparse.Namespace) -> CheckRequest:
    from sslviz.app.check import CheckRequest

    return CheckRequest(
        recording=args.recording,
        array=args.array,
        truth_deg=args.truth,
        json_path=args.json,
        fix_path=args.fix,
        quiet=args.quiet,
        save_path=args.save,
    )


def live_request(args: argparse.Namespace) -> LiveRequest:
    from sslviz.app.setup import LiveRequest

    return LiveRequest(
        device=None if args.device is None else str(args.device),
        engine=engine_request(args),
        outputs=outputs(args),
        rate_hz=args.rate,
        duration_s=args.duration,
        record_dir=None if args.no_record else args.record_dir,
        block_samples=args.block,
        latency=args.latency,
        check=not args.no_check,
    )


if __name__ == "__main__":
    sys.exit(main())
