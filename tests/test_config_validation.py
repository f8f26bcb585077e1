"""Configuration checks (issue 10): every field's type, range and unit; the size budget; `mode`
in [engine]; unknown keys and tables. Each bad input is one SslvizError line naming the key."""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sslviz.cli import main
from sslviz.engine.budget import LIMIT_BYTES, check_budget, chunk_frames, sizes_bytes
from sslviz.engine.config import RULES, EngineConfig
from sslviz.engine.engine import Engine
from sslviz.engine.geometry import ArrayGeometry
from sslviz.errors import SslvizError
from sslviz.files.presets import PRESETS_DIR, list_presets, load_array
from sslviz.files.sidecar import read_toml

REPO = Path(__file__).resolve().parents[1]
RECORDING = REPO / "recordings" / "tirot-1m-az030.wav"
TRIANGLE = load_array("triangle-20cm")
NAN, INF = math.nan, math.inf


def one_line_error(call: Any, *fragments: str) -> str:
    with pytest.raises(SslvizError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


# ------------------------------------------------------------------------------------------
# Types and ranges, in EngineConfig.validate (so the Python API gets them too)
# ------------------------------------------------------------------------------------------

# (field, bad value, fragments of the message besides the field's name)
BAD_VALUES: list[tuple[str, Any, tuple[str, ...]]] = [
    ("hop_samples", 256.0, ("256.0", "whole number", "1..512", "samples")),
    ("frame_samples", 512.5, ("512.5", "whole number", "samples")),
    ("n_subwindows", 2.5, ("2.5", "whole number", "1..16")),
    ("tracker_predict_every", 2.0, ("2.0", "whole number", "frames")),
    ("hop_samples", True, ("true", "whole number")),
    ("n_subwindows", 10**400, ("whole number", "1..16")),
    ("hop_samples", 600, ("600", "1..512", "frame_samples = 512")),
    ("sample_rate_hz", 1000, ("1000", "8000..384000 Hz")),
    ("speed_of_sound_m_s", NAN, ("nan", "finite", "> 0 m/s")),
    ("speed_of_sound_m_s", INF, ("inf", "finite", "m/s")),
    ("speed_of_sound_m_s", -343.0, ("-343.0", "> 0 m/s")),
    ("noise_window_s", NAN, ("nan", "finite", "> 0 s")),
    ("lag_margin_samples", -1, ("-1", ">= 0 samples")),
    ("lag_margin_samples", 2.0, ("2.0", "whole number")),
    ("lag_step_samples", 0.3, ("0.3", "1/n samples")),
    ("lag_step_samples", 2.0, ("2.0", "(0, 1] samples")),
    ("band_hz", (300.0, 9000.0), ("9000.0", "8000 Hz", "half of sample_rate_hz = 16000")),
    ("band_hz", (4000.0, 300.0), ("low < high",)),
    ("band_hz", (NAN, 4000.0), ("nan", "finite")),
    ("activity_gate_db", NAN, ("nan", "finite", "dB")),
    ("activity_gate_db", INF, ("inf", "finite", "dB")),
    ("motion_sigma_samples", NAN, ("nan", "finite", "> 0 samples")),
    ("likelihood_temperature", INF, ("inf", "finite", "> 0")),
    ("likelihood_floor", 0.0, ("0.0", "(0, 1]")),
    ("phat_beta", 1.5, ("1.5", "(0, 1]")),
    ("source_distance_m", -1.0, ("-1.0", "> 0 m", "far field")),
    ("source_distance_m", INF, ("inf", "finite")),
    ("tracker_switch_prob", 0.5, ("0.5", "[0, 0.5)")),
    ("tracker_max_speed_dps", NAN, ("nan", "deg/s")),
    ("azimuth_step_deg", 7.0, ("7.0", "divide 360")),
    ("azimuth_step_deg", 0.7, ("0.7", "divide 360")),
    ("azimuth_step_deg", 0.0, ("0.0", "(0, 360] deg")),
    ("azimuth_step_deg", 5e-324, ("5e-324", "divide 360")),
    ("lag_step_samples", 5e-324, ("5e-324", "1/n samples")),
    ("use_bayes", 1, ("1", "true or false")),
    ("tracker", "yes", ('"yes"', "true or false")),
    ("weighting", "phatt", ('"phatt"', '"none", "phat"', 'did you mean "phat"')),
    ("subwindow_combine", "avg", ('"avg"', '"product", "average"')),
    ("likelihood", "expo", ('"expo"', 'did you mean "exp"')),
    ("localize_from", "xcor", ('"xcor"', 'did you mean "xcorr"')),
    ("mode", "papr", ('"papr"', 'did you mean "paper"')),
]


@pytest.mark.parametrize("mode", ["paper", "best"])
@pytest.mark.parametrize(("key", "value", "fragments"), BAD_VALUES)
def test_validate_names_the_key_value_range_and_unit(
    mode: str, key: str, value: Any, fragments: tuple[str, ...]
) -> None:
    config = dataclasses.replace(EngineConfig.for_mode(mode), **{key: value})
    message = one_line_error(config.validate, f"{key} = ", *fragments)
    assert message.startswith("engine config: "), message


def test_every_field_has_a_rule_and_the_modes_pass() -> None:
    assert list(RULES) == [f.name for f in dataclasses.fields(EngineConfig)]
    for mode in ("paper", "best"):
        assert EngineConfig.for_mode(mode).validate() == EngineConfig.for_mode(mode)


@pytest.mark.parametrize("key", [k for k, r in RULES.items() if r.kind in ("int", "float")])
def test_every_number_field_refuses_nan(key: str) -> None:
    config = dataclasses.replace(EngineConfig.best(), **{key: NAN})
    one_line_error(config.validate, f"{key} = nan must be a ")


@pytest.mark.parametrize("step", [0.1, 0.2, 0.25, 0.5, 2.0, 7.5, 45.0, 360.0, 1 / 3])
def test_azimuth_steps_that_divide_360_are_accepted(step: float) -> None:
    config = EngineConfig.best(azimuth_step_deg=step).validate()
    engine = Engine(TRIANGLE, config)
    assert engine.localizer.azimuth_grid_deg.size == round(360 / step)


def test_a_tenth_of_a_degree_runs() -> None:
    engine = Engine(TRIANGLE, EngineConfig.paper(azimuth_step_deg=0.1))
    batch = engine.process(np.random.default_rng(0).standard_normal((4096, 3)) * 0.1)
    assert batch.localization_likelihood.shape[1] == 3600


# ------------------------------------------------------------------------------------------
# The same through a file: the path, then [engine], then the key
# ------------------------------------------------------------------------------------------

TOML_CASES = [
    ("hop_samples = 256.0", "hop_samples = 256.0"),
    ("frame_samples = 512.5", "frame_samples = 512.5"),
    ("n_subwindows = 2.5", "n_subwindows = 2.5"),
    ("speed_of_sound_m_s = nan", "speed_of_sound_m_s = nan"),
    ("speed_of_sound_m_s = inf", "speed_of_sound_m_s = inf"),
    ("noise_window_s = nan", "noise_window_s = nan"),
    ("lag_margin_samples = -1", "lag_margin_samples = -1"),
    ("band_hz = [300.0, 9000.0]", "band_hz = [300.0, 9000.0]"),
    ("activity_gate_db = nan", "activity_gate_db = nan"),
    ("motion_sigma_samples = nan", "motion_sigma_samples = nan"),
    ("likelihood_temperature = inf", "likelihood_temperature = inf"),
    ('weighting = "phatt"', 'did you mean "phat"'),
    ('mode = "papr"', 'mode = "papr"'),
    ("mode = 1", "mode = 1"),
    ("hop_sample = 128", "hop_sample (did you mean hop_samples?)"),
]


@pytest.mark.parametrize(("body", "fragment"), TOML_CASES)
def test_engine_table_errors_name_the_file_and_key(
    tmp_path: Path, body: str, fragment: str
) -> None:
    path = tmp_path / "cfg.toml"
    path.write_text(f"[engine]\n{body}\n")
    message = one_line_error(lambda: read_toml(path), fragment)
    assert message.startswith(f"{path}: [engine] "), message


def test_a_float_in_a_float_field_may_be_written_as_an_integer(tmp_path: Path) -> None:
    path = tmp_path / "cfg.toml"
    path.write_text("[engine]\nspeed_of_sound_m_s = 340\nband_hz = [300, 4000]\n")
    config = read_toml(path).engine_config()
    assert config.speed_of_sound_m_s == 340.0 and isinstance(config.speed_of_sound_m_s, float)
    assert config.band_hz == (300.0, 4000.0)


# ------------------------------------------------------------------------------------------
# The size budget
# ------------------------------------------------------------------------------------------

ABSURD: list[tuple[dict[str, Any], str]] = [
    ({"speed_of_sound_m_s": 1e-9}, "Bayes motion model"),
    ({"speed_of_sound_m_s": 1.0}, "Bayes motion model"),
    ({"speed_of_sound_m_s": 5e-324}, "Bayes motion model"),
    ({"lag_margin_samples": 100000}, "Bayes motion model"),
    ({"lag_step_samples": 0.001}, "Bayes motion model"),
    ({"noise_window_s": 1e9}, "noise window"),
    ({"tracker_max_speed_dps": 1e7}, "tracker grid"),
    ({"azimuth_step_deg": 0.001}, "azimuth grid"),
    ({"frame_samples": 10**8}, "frames"),
    ({"frame_samples": 10**30, "hop_samples": 10**29}, "frames"),
    ({"lag_step_samples": 1e-300}, "Bayes motion model"),
    ({"azimuth_step_deg": 1e-300}, "azimuth grid"),
    ({"tracker_speed_step_dps": 5e-324}, "tracker grid"),
    ({"tracker_speed_step_dps": 1e-300}, "tracker grid"),
    ({"frame_samples": 2**22, "subwindow_samples": 2**21}, "sub-window spectra"),
]


@pytest.mark.parametrize("mode", ["paper", "best"])
@pytest.mark.parametrize(("overrides", "item"), ABSURD)
def test_budget_refuses_absurd_sizes(mode: str, overrides: dict[str, Any], item: str) -> None:
    config = EngineConfig.for_mode(mode, **overrides)
    message = one_line_error(lambda: Engine(TRIANGLE, config), item, "over the limit of 256 MB")
    assert "check " in message  # which keys to look at


def test_budget_refuses_mics_100_m_apart() -> None:
    far = ArrayGeometry(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 0.0]]))
    one_line_error(lambda: Engine(far, EngineConfig.best()), "mic spacing", "256 MB")


@pytest.mark.parametrize(("value", "shown"), [(1e300, "1e+300"), (-1001.0, "-1001"), (NAN, "nan")])
def test_mic_coordinates_have_a_range(value: float, shown: str) -> None:
    positions = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    positions[2, 1] = value
    one_line_error(lambda: ArrayGeometry(positions), f"mic 2 y = {shown} m", "[-1000, 1000] m")


def test_a_mic_at_1e300_in_a_sidecar_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "far.toml"
    path.write_text("[array]\nmics = [[0, 0, 0], [1e300, 0, 0], [0, 0.1, 0]]\n")
    one_line_error(lambda: read_toml(path), str(path), "mic 1 x = 1e+300 m")


@pytest.mark.parametrize("preset", list_presets())
@pytest.mark.parametrize("mode", ["paper", "best"])
def test_every_preset_fits_the_budget_with_room_to_spare(preset: str, mode: str) -> None:
    geometry, config = load_array(preset), EngineConfig.for_mode(mode)
    total = sum(size for _, size in sizes_bytes(geometry, config).values())
    assert total < LIMIT_BYTES / 8
    check_budget(geometry, config)


def test_budget_counts_what_the_engine_builds() -> None:
    for config in (EngineConfig.paper(), EngineConfig.best(), EngineConfig.best(n_subwindows=7)):
        engine = Engine(TRIANGLE, config)
        sizes = sizes_bytes(TRIANGLE, config)
        n_lags = engine.lags_samples.size
        assert f"x {n_lags} delay states" in sizes["delay states"][0]
        assert sizes["delay states"][0].startswith(f"{engine.chunk_frames} frames")
        speeds = engine.tracker.speeds_dps.size
        assert sizes["tracker grid"][0] == f"{speeds} speeds x 360 azimuths"
        assert sizes["noise window"][0].startswith(f"{engine.gate.window_frames} frames")
    assert chunk_frames(3 * 49) == 136 and chunk_frames(3 * 4 * 25) == 66


def test_budget_is_a_limit_not_a_guess() -> None:
    # Just under and just over a limit set at the estimate itself.
    config = EngineConfig.best()
    total = sum(size for _, size in sizes_bytes(TRIANGLE, config).values())
    check_budget(TRIANGLE, config, limit_bytes=total)
    one_line_error(lambda: check_budget(TRIANGLE, config, limit_bytes=total - 1), "over the limit")


# ------------------------------------------------------------------------------------------
# mode as a key of [engine]
# ------------------------------------------------------------------------------------------


def test_mode_key_starts_from_that_mode() -> None:
    assert EngineConfig.from_dict({"mode": "paper"}) == EngineConfig.paper()
    assert EngineConfig.from_dict({"mode": "paper"}, EngineConfig.best()).mode == "paper"
    overlaid = EngineConfig.from_dict({"mode": "paper", "hop_samples": 128}, EngineConfig.best())
    assert overlaid == EngineConfig.paper(hop_samples=128)
    assert EngineConfig.from_dict({"mode": "best"}, EngineConfig.paper()) == EngineConfig.best()


def test_a_written_config_reads_back_through_its_mode(tmp_path: Path) -> None:
    from sslviz.files.engine_table import engine_toml

    for config in (EngineConfig.paper(), EngineConfig.best(), EngineConfig.paper(hop_samples=128)):
        path = tmp_path / "engine.toml"
        path.write_text(engine_toml(config))
        # Whatever the base: the mode key sets it (paper's None fields included).
        assert read_toml(path).engine_config(EngineConfig.best()) == config


def _replay_csv(tmp_path: Path, sidecar_engine: str, *flags: str) -> tuple[str, str]:
    folder = tmp_path / f"rec{len(list(tmp_path.iterdir()))}"
    folder.mkdir()
    wav = folder / RECORDING.name
    shutil.copy(RECORDING, wav)
    sidecar = RECORDING.with_suffix(".toml").read_text()
    wav.with_suffix(".toml").write_text(sidecar + sidecar_engine)
    out = folder / "out.csv"
    assert main(["replay", str(wav), "--csv", str(out), *flags]) == 0
    return out.read_text(), str(folder)


def test_sidecar_mode_is_the_mode_that_runs(tmp_path: Path, capsys) -> None:
    paper, _ = _replay_csv(tmp_path, "", "--mode", "paper")
    capsys.readouterr()
    from_file, _ = _replay_csv(tmp_path, '\n[engine]\nmode = "paper"\n')
    assert "mode paper" in capsys.readouterr().err
    assert from_file == paper
    # The file's mode is a later layer than --mode, so it wins (README, config layers).
    flag_too, _ = _replay_csv(tmp_path, '\n[engine]\nmode = "paper"\n', "--mode", "best")
    assert "mode paper" in capsys.readouterr().err
    assert flag_too == paper
    # --config is later still: its mode sets the sidecar's [engine] aside.
    config = tmp_path / "best.toml"
    config.write_text('[engine]\nmode = "best"\n')
    best, _ = _replay_csv(tmp_path, "")
    capsys.readouterr()
    over, _ = _replay_csv(tmp_path, '\n[engine]\nmode = "paper"\n', "--config", str(config))
    assert "mode best" in capsys.readouterr().err
    assert over == best != paper


# ------------------------------------------------------------------------------------------
# Unknown keys and tables
# ------------------------------------------------------------------------------------------

ARRAY = "[array]\nmics = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]\n"
UNKNOWN: list[tuple[str, tuple[str, ...]]] = [
    ("[arary]\nmics = [[0, 0, 0], [0.1, 0, 0]]\n", ("unknown table [arary]", "[array]")),
    (ARRAY + "[truht]\nazimuth_deg = 30.0\n", ("unknown table [truht]", "did you mean [truth]")),
    (ARRAY + "[engnie]\nhop_samples = 128\n", ("[engnie]", "did you mean [engine]")),
    (ARRAY + "chanels = [2, 0, 1]\n", ("[array] unknown key chanels", "did you mean channels")),
    (ARRAY + "nchannels = 4\n", ("nchannels", "did you mean n_channels")),
    (ARRAY + "[truth]\nazimut_deg = 30.0\n", ("[truth] unknown key azimut_deg", "azimuth_deg")),
    (ARRAY + "[truth]\nazimuth_deg = 30.0\nspeech = [[0, 1]]\n", ("speech", "speech_s")),
    ('name = "x"\n' + ARRAY, ("unknown table [name]",)),
    (ARRAY + "[engine]\nspeed_of_sound = 340.0\n", ("speed_of_sound_m_s",)),
]


@pytest.mark.parametrize(("text", "fragments"), UNKNOWN)
def test_unknown_keys_and_tables_are_errors(
    tmp_path: Path, text: str, fragments: tuple[str, ...]
) -> None:
    path = tmp_path / "file.toml"
    path.write_text(text)
    message = one_line_error(lambda: read_toml(path), *fragments)
    assert message.startswith(f"{path}: "), message


def test_recording_table_is_free_form(tmp_path: Path) -> None:
    path = tmp_path / "file.toml"
    path.write_text(ARRAY + '[recording]\nanything = "goes"\nsample_rate_hz = 48000\n')
    assert read_toml(path).recording == {"anything": "goes", "sample_rate_hz": 48000}


@pytest.mark.parametrize(
    "path",
    sorted((REPO / "recordings").glob("*.toml")) + sorted(PRESETS_DIR.glob("*.toml")),
    ids=lambda p: p.name,
)
def test_every_bundled_file_still_loads(path: Path) -> None:
    meta = read_toml(path)
    assert meta.array is not None
    Engine(meta.array, meta.engine_config())


# ------------------------------------------------------------------------------------------
# End to end: exit 2, one stderr line
# ------------------------------------------------------------------------------------------

END_TO_END = [
    ("hop_samples = 256.0", "hop_samples = 256.0"),
    ("speed_of_sound_m_s = nan", "speed_of_sound_m_s = nan"),
    ("speed_of_sound_m_s = 1e-9", "256 MB"),
    ("tracker_max_speed_dps = 1e7", "tracker grid"),
    ('weighting = "phatt"', "weighting"),
    ("hop_sample = 128", "did you mean hop_samples"),
]


@pytest.mark.parametrize(("body", "fragment"), END_TO_END)
def test_replay_with_a_bad_config_exits_2_with_one_line(
    tmp_path: Path, capsys, body: str, fragment: str
) -> None:
    config = tmp_path / "cfg.toml"
    config.write_text(f"[engine]\n{body}\n")
    out = tmp_path / "out.csv"
    code = main(["replay", str(RECORDING), "--config", str(config), "--csv", str(out)])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith("sslviz: error: "), err
    assert fragment in lines[0], err


# Under a 2 GB address-space cap, each absurd config fails at once with its message; before the
# budget they allocated until they failed (or ran for a minute, at speed_of_sound_m_s = 1.0).
CAPPED = [
    "speed_of_sound_m_s = 1e-9",
    "speed_of_sound_m_s = 1.0",
    "lag_margin_samples = 100000",
    "lag_step_samples = 0.001",
    "noise_window_s = 1e9",
    "tracker_max_speed_dps = 1e7",
]


def test_absurd_configs_fail_fast_under_a_memory_cap(tmp_path: Path) -> None:
    configs = []
    for k, body in enumerate(CAPPED):
        path = tmp_path / f"cfg{k}.toml"
        path.write_text(f"[engine]\n{body}\n")
        configs.append(str(path))
    script = textwrap.dedent(
        f"""
        import sys
        from sslviz.cli import main
        for cfg in {configs!r}:
            code = main(["replay", {str(RECORDING)!r}, "--config", cfg, "--csv", cfg + ".csv"])
            print("exit", code, flush=True)
        """
    )
    limit_kb = 2_000_000
    result = subprocess.run(
        ["bash", "-c", f'ulimit -v {limit_kb} && exec "$0" -c "$1"', sys.executable, script],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert result.stdout.split("\n")[:-1] == ["exit 2"] * len(CAPPED), result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == len(CAPPED), result.stderr
    assert all(line.startswith("sslviz: error: ") and "256 MB" in line for line in lines)
    assert "Traceback" not in result.stderr and "MemoryError" not in result.stderr


def test_replay_refuses_an_oversized_config_before_writing(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from sslviz.cli import main

    cfg = tmp_path / "huge.toml"
    cfg.write_text("[engine]\nlag_margin_samples = 1000\n")
    out = tmp_path / "out.csv"
    rec = Path(__file__).resolve().parents[1] / "recordings" / "tirot-1m-az030.wav"
    assert main(["replay", str(rec), "--config", str(cfg), "--csv", str(out)]) == 2
    err = capsys.readouterr().err
    assert "engine config too large" in err and err.count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == [cfg]


# ------------------------------------------------------------------------------------------
# engine_toml round-trips every config, None values included (`false` = off in TOML)
# ------------------------------------------------------------------------------------------

OPTIONAL = sorted(name for name, rule in RULES.items() if rule.none)


def _field_values(name: str) -> st.SearchStrategy[Any]:
    """Values of field ``name`` that its rule allows (named bounds are left to validate)."""
    rule = RULES[name]
    special = {  # fields with more than a range: whole steps, or sizes the tests can afford
        "sample_rate_hz": st.sampled_from([8000, 16000, 44100, 384000]),
        "azimuth_step_deg": st.sampled_from([0.1, 0.5, 1.0, 2.0, 5.0, 360.0]),
        "lag_step_samples": st.sampled_from([1.0, 0.5, 0.25, 0.125, 1 / 3]),
    }
    if name in special:
        base = special[name]
    elif rule.kind == "bool":
        base = st.booleans()
    elif rule.kind == "choice":
        base = st.sampled_from(rule.choices)
    elif rule.kind == "band":
        base = st.tuples(
            st.floats(0.0, 1000.0), st.floats(1000.0, 4000.0, exclude_min=True)
        ).filter(lambda band: band[0] < band[1])
    elif rule.kind == "int":
        low = int(rule.low) if isinstance(rule.low, int | float) else 1
        high = int(rule.high) if isinstance(rule.high, int | float) else 4096
        base = st.integers(low, min(high, low + 4096))
    else:
        low = rule.low if isinstance(rule.low, int | float) else -1e3
        high = rule.high if isinstance(rule.high, int | float) else 1e6
        base = st.floats(
            low, high, exclude_min=rule.open_low, exclude_max=rule.open_high, allow_nan=False
        )
    return st.one_of(st.none(), base) if rule.none else base


@st.composite
def engine_configs(draw: st.DrawFn) -> EngineConfig:
    start = EngineConfig.for_mode(draw(st.sampled_from(["paper", "best"])))
    names = draw(st.sets(st.sampled_from([n for n in RULES if n != "mode"])))
    config = dataclasses.replace(start, **{n: draw(_field_values(n)) for n in sorted(names)})
    try:
        return config.validate()
    except SslvizError:
        assume(False)
        raise


@settings(max_examples=200, deadline=None, derandomize=True)
@given(config=engine_configs(), other=st.sampled_from(["paper", "best"]))
def test_engine_toml_round_trips_every_config(config: EngineConfig, other: str) -> None:
    from sslviz.files.engine_table import engine_from_table, engine_toml

    text = engine_toml(config)
    table = tomllib.loads(text)["engine"]
    assert set(table) == set(config.to_dict())  # every field written, no comments needed
    for name in OPTIONAL:
        assert (table[name] is False) == (getattr(config, name) is None)
    read = engine_from_table(table, EngineConfig.for_mode(other), None)
    assert read == config and read.mode == config.mode
    assert EngineConfig.from_dict(table, EngineConfig.for_mode(other)) == config


def test_false_turns_an_optional_field_off_over_any_base(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        "[engine]\nband_hz = false\nactivity_gate_db = false\nsource_distance_m = false\n"
    )
    for base in (EngineConfig.paper(), EngineConfig.best()):
        config = read_toml(path).engine_config(base)
        assert (config.band_hz, config.activity_gate_db, config.source_distance_m) == (None,) * 3
        assert config == dataclasses.replace(
            base, band_hz=None, activity_gate_db=None, source_distance_m=None
        )


def test_files_written_with_none_comments_still_read_as_before(tmp_path: Path) -> None:
    # The former writer put a None field as a comment: absent, so the base's value (here the
    # mode's, which is what was written).
    path = tmp_path / "old.toml"
    path.write_text(
        '# band_hz = (none)\n# activity_gate_db = (none)\n[engine]\nmode = "paper"\n'
        "hop_samples = 128\n"
    )
    assert read_toml(path).engine_config(EngineConfig.best()) == EngineConfig.paper(hop_samples=128)


@pytest.mark.parametrize("name", OPTIONAL)
def test_true_in_an_optional_field_is_refused(tmp_path: Path, name: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(f"[engine]\n{name} = true\n")
    one_line_error(
        lambda: read_toml(path).engine_config(EngineConfig.best()),
        f"{name} = true",
        f"(or false: {RULES[name].none})",
    )
