"""Road condition maps from a log (``python -m road_env.runtime.condition``).

A log in (any format of :mod:`road_env.ingest.formats`, any rate: a phone's export, a
logger's CSV, the runtime's input CSV with ``speed``, ``lat`` and ``lon`` columns), a road
condition table and map out:

1. the log is prepared (:func:`road_env.ingest.prepare.prepare_log`: uniform clock, the
   vertical of 3 axes, GPS merged) at the rate :func:`road_env.ingest.rate.plan_rate`
   chooses for the gain file (its own rate, the log converted, or the file discretised
   for the log's rate);
2. the road is recovered by the streaming runtime (:class:`road_env.runtime.StreamingRecoverer`);
3. the profile against chainage at ``--spacing`` and the IRI per ``--segment`` metres
   (:mod:`road_env.condition`, the same distance profile as
   :mod:`road_env.runtime.roughness`), each segment with its start and end coordinates,
   mean speed, condition band and flags (speed below ``--min-speed``, wheel airborne).

Outputs in ``--out`` (made if missing; staged beside it and moved into place together
once all are written, so a failed run leaves an earlier map as it was): ``segments.csv``,
``segments.geojson`` (an RFC 7946 FeatureCollection, one LineString per segment, ``[lon,
lat]``, with GPS only), ``profile.csv`` (``chainage_m, elevation_m``: what ASTM E1926 and
ProVAL read) and ``condition.png`` (IRI along the route coloured by band, the speed
below).

Exit status (the contract of every command, :mod:`road_env.cli_support`): 0 done; 2 bad
arguments or files (a number outside its range, a log without speed: give GPS, a speed
column or ``--speed``; --out or one of its files an input however spelled); 3 bad data
(file, line and column named; a figure that cannot be drawn); 4 I/O error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from road_env.cli_support import (
    MAX_SPEED,
    DataError,
    StagedFiles,
    UsageError,
    bounded_float,
    check_output_dir,
    refuse_overwrite,
    run_cli,
    say,
)
from road_env.condition import (
    BANDS,
    DEFAULT_MIN_SPEED,
    DEFAULT_SPACING,
    Segment,
    airborne_mask,
    chainage,
    distance_profile,
    segments,
)
from road_env.gainfile import GainFile, read_gain_file
from road_env.ingest.cli import SPEED_TYPE, add_log_arguments, contract_errors, log_reads
from road_env.ingest.clock import median_rate
from road_env.ingest.formats import read_log
from road_env.ingest.prepare import PreparedLog, prepare_log
from road_env.ingest.rate import plan_rate
from road_env.ingest.tables import LogError
from road_env.iri import MAX_SPACING
from road_env.runtime.airborne import airborne_ratio
from road_env.runtime.recoverer import BadSampleError, StreamingRecoverer

__all__ = ["MAP_FILES", "SEGMENT_COLUMNS", "ConditionMap", "add_condition_arguments",
           "build_parser", "condition_map", "geojson", "main", "plot", "read_gains",
           "segments_csv", "write_map"]

#: The files of --out (segments.geojson with GPS only, condition.png unless --no-figure).
MAP_FILES = ("segments.csv", "segments.geojson", "profile.csv", "condition.png")
#: Longest --segment, m.
MAX_SEGMENT = 100_000.0

SEGMENT_COLUMNS = ("segment", "start_m", "end_m", "iri_m_per_km", "band", "mean_speed_m_s",
                   "min_speed_m_s", "low_speed", "airborne", "start_lat", "start_lon",
                   "end_lat", "end_lon", "start_time_s", "end_time_s")
_BLOCK = 1 << 16


class ConditionMap:
    """The result of :func:`condition_map`: segments, profile, speed, and the summary;
    ``airborne_share`` the share of samples the runtime found airborne (None where the
    gain file does not run its lift-off test)."""

    def __init__(self, segment_rows: list[Segment], chainage: np.ndarray,
                 profile: np.ndarray, rows: np.ndarray, speed: np.ndarray,
                 summary: list[str], where: str) -> None:
        self.segments = segment_rows
        self.chainage = chainage
        self.profile = profile
        self.rows = rows
        self.speed = speed
        self.summary = summary
        self.where = where
        self.airborne_share = (float(np.mean(rows[:, 2])) if rows.shape[1] == 3 and rows.size
                               else None)


def recover(prepared: PreparedLog, gain_file: GainFile) -> np.ndarray:
    """The runtime's rows for a prepared log, in blocks: ``(time, road)``, and its
    ``airborne`` column (0/1) where the gain file runs the lift-off test (both
    accelerometers, linear-phase: :mod:`road_env.runtime.airborne`)."""
    missing = [c for c in gain_file.sensor_columns if c not in prepared.sensors]
    if missing:
        raise UsageError(f"the gain file needs {', '.join(missing)}; the log has "
                         f"{', '.join(prepared.sensors)}")
    columns = [prepared.sensors.index(c) for c in gain_file.sensor_columns]
    recoverer = StreamingRecoverer(gain_file,
                                   airborne_column=airborne_ratio(gain_file) is not None)
    speed = prepared.speed if gain_file.policy is not None else None
    rows = []
    try:
        for start in range(0, prepared.times.size, _BLOCK):
            end = start + _BLOCK
            rows.append(recoverer.push(prepared.accel[start:end, columns],
                                       prepared.times[start:end],
                                       None if speed is None else speed[start:end]))
        rows.append(recoverer.finish())
    except BadSampleError as error:  # the runtime's bounds: named by the log's line
        raise DataError(f"{prepared.line_of(error.index)}: {error.reason} (at "
                        f"{float(prepared.times[error.index]):.6g} s)") from None
    return np.vstack(rows)


def condition_map(args: argparse.Namespace, gain_file: GainFile) -> ConditionMap:
    """Read, prepare, recover and segment the log ``args`` name (see the module docstring).
    """
    log = read_log(args.input, args.format, args.gps)
    try:
        rate = args.rate if args.rate is not None else median_rate(log.times)
        nominal = float(round(rate)) if abs(round(rate) - rate) <= 0.01 * rate else rate
        plan = plan_rate(gain_file, nominal)
    except ValueError as error:  # no rate, or one outside the supported range
        raise LogError(log.where, f"{error} (--rate states the log's rate)") from None
    target = gain_file.sample_rate_hz if plan.converts else nominal
    prepared = prepare_log(log, target, gravity_cutoff_hz=args.gravity_cutoff,
                           max_gap_s=args.max_gap)
    summary = list(prepared.summary)
    if plan.message:
        summary.append(f"warning: {plan.message}")
    used = gain_file if plan.converts else gain_file.at_rate(prepared.rate_hz)
    constant = getattr(args, "speed", None)
    if constant is not None:  # --speed: a constant speed instead of the log's
        prepared.speed = np.full(prepared.times.size, float(constant))
        summary.append(f"speed {constant:g} m/s throughout (--speed)")
    if prepared.speed is None:
        raise LogError(prepared.where, "no speed: the log has no GPS and no speed column "
                       "(give --gps CSV or --speed M/S)", status=2)
    rows = recover(prepared, used)
    times = rows[:, 0]
    speed = np.interp(times, prepared.times, prepared.speed)
    lat = lon = None
    if prepared.lat is not None:
        lat = np.interp(times, prepared.times, prepared.lat)
        lon = np.interp(times, prepared.times, prepared.lon)
    airborne = None
    if rows.shape[1] == 3:  # the runtime's own lift-off test, spans as it bridged them
        airborne = rows[:, 2] > 0
    elif prepared.sensors == ("sprung_accel", "unsprung_accel"):
        mask = airborne_mask(prepared.accel, gain_file.car).astype(float)
        airborne = np.interp(times, prepared.times, mask) > 0
    try:
        x, profile, passed = distance_profile(times, rows[:, 1], speed, args.spacing)
    except ValueError as error:  # more profile points than fit: before they are allocated
        raise UsageError(f"--spacing: {error}") from None
    if not (np.all(np.isfinite(rows)) and np.all(np.isfinite(profile))):
        raise DataError(f"{prepared.where}: the recovered road is not finite (the log "
                        "holds accelerations too large for the recovery)")
    if x.size == 0 or x[-1] < args.segment:
        raise LogError(prepared.where, f"the drive covers {x[-1] if x.size else 0:.1f} m: "
                       f"shorter than one --segment of {args.segment:g} m")
    table = segments(times, rows[:, 1], speed, args.segment, spacing=args.spacing,
                     min_speed=args.min_speed, lat=lat, lon=lon, airborne=airborne,
                     profile=(x, profile, passed))
    unknown = [k for k, s in enumerate(table) if not all(math.isfinite(v) for v in (
        s.iri, s.mean_speed, s.min_speed, s.start_m, s.end_m))]
    if unknown:
        raise DataError(f"{prepared.where}: segment {unknown[0]}: the IRI is not finite (the "
                        "recovered road holds values too large for it)")
    summary.append(f"{len(table)} segments of {args.segment:g} m over {x[-1]:.0f} m, "
                   f"{sum(s.low_speed for s in table)} below {args.min_speed:g} m/s"
                   + ("" if airborne is None else
                      f", {sum(bool(s.airborne) for s in table)} with the wheel airborne")
                   + ("" if rows.shape[1] < 3 else
                      f" ({100 * float(np.mean(airborne)):.2f} % of the samples)"))
    return ConditionMap(table, x, profile, rows, speed, summary, prepared.where)


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.9g}"
    return str(value)


def segments_csv(table: list[Segment]) -> str:
    """The segment table as CSV (:data:`SEGMENT_COLUMNS`)."""
    lines = [",".join(SEGMENT_COLUMNS)]
    for k, s in enumerate(table):
        values = (k, s.start_m, s.end_m, s.iri, s.band, s.mean_speed, s.min_speed,
                  s.low_speed, s.airborne, s.start_lat, s.start_lon, s.end_lat, s.end_lon,
                  s.start_time, s.end_time)
        lines.append(",".join(_cell(v) for v in values))
    return "\n".join(lines) + "\n"


def geojson(table: list[Segment], source: str = "") -> dict:
    """An RFC 7946 FeatureCollection: one LineString per segment, ``[lon, lat]`` rounded
    to 1e-7 degrees (about 1 cm), IRI, band, speed and flags as properties."""
    features = []
    for k, s in enumerate(table):
        path = [[round(lon, 7), round(lat, 7)] for lon, lat in s.path]
        deduplicated = [p for i, p in enumerate(path) if i == 0 or p != path[i - 1]]
        if len(deduplicated) < 2:  # standing still: a LineString needs two positions
            deduplicated = [path[0], path[-1]]
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": deduplicated},
            "properties": {"segment": k, "start_m": round(s.start_m, 3),
                           "end_m": round(s.end_m, 3), "iri_m_per_km": round(s.iri, 4),
                           "band": s.band, "mean_speed_m_s": round(s.mean_speed, 3),
                           "low_speed": s.low_speed, "airborne": s.airborne,
                           "source": source}})
    return {"type": "FeatureCollection", "features": features}


def plot(result: ConditionMap, path: Path, title: str,
         min_speed: float = DEFAULT_MIN_SPEED) -> None:
    """IRI along the route, bars coloured by band, with the speed below and, with GPS,
    the route coloured by band beside them."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    table = result.segments
    starts = np.array([s.start_m for s in table]) / 1000
    widths = np.array([s.end_m - s.start_m for s in table]) / 1000
    values = np.array([s.iri for s in table])
    colours = {name: colour for name, _, colour in BANDS}
    with_map = bool(table[0].path)
    fig = plt.figure(figsize=(13.5 if with_map else 10, 5.6))
    grid = fig.add_gridspec(2, 2 if with_map else 1, height_ratios=[2.2, 1],
                            width_ratios=[2.6, 1] if with_map else None)
    top = fig.add_subplot(grid[0, 0])
    bottom = fig.add_subplot(grid[1, 0], sharex=top)
    if with_map:
        _route(fig.add_subplot(grid[:, 1]), table, colours)
    top.bar(starts, values, width=widths, align="edge",
            color=[colours[s.band] for s in table], edgecolor="white", linewidth=0.4)
    flagged = [s for s in table if s.low_speed or s.airborne]
    for s in flagged:
        top.bar(s.start_m / 1000, s.iri, width=(s.end_m - s.start_m) / 1000, align="edge",
                fill=False, hatch="///", edgecolor="#555555", linewidth=0)
    ceiling = max(float(values.max()) * 1.15, BANDS[-2][1] * 1.25)
    low = 0.0
    for name, upper, colour in BANDS:  # the bands as a light background, named at right
        top.axhspan(low, min(upper, ceiling), color=colour, alpha=0.13, linewidth=0,
                    zorder=0)
        top.text(1.005, (low + min(upper, ceiling)) / 2, name, va="center", fontsize=8,
                 color="#333333", transform=top.get_yaxis_transform())
        low = upper
    top.set_ylabel("IRI (m/km)")
    top.set_ylim(0, ceiling)
    handles = [Patch(color=colour, label=f"{name}") for name, _, colour in BANDS]
    if flagged:
        handles.append(Patch(fill=False, hatch="///", edgecolor="#555555",
                             label="flagged (slow or airborne)"))
    top.legend(handles=handles, ncol=len(handles), fontsize=8, loc="upper left",
               frameon=False)
    mean = float(np.sum(values * widths) / np.sum(widths))
    top.set_title(f"{title}: mean IRI {mean:.2f} m/km over {result.chainage[-1] / 1000:.2f} "
                  f"km, {len(table)} segments", fontsize=10)
    top.grid(axis="y", alpha=0.3)
    top.tick_params(labelbottom=False)  # the chainage is read off the speed panel
    distance = chainage(result.rows[:, 0], result.speed) / 1000
    bottom.plot(distance, result.speed * 3.6, color="#2b6a99", linewidth=1.0)
    bottom.axhline(min_speed * 3.6, color="#555555", linewidth=0.8, linestyle=":")
    bottom.text(0.005, min_speed * 3.6, f"cut-off {min_speed * 3.6:.0f} km/h", fontsize=8,
                va="bottom", color="#555555", transform=bottom.get_yaxis_transform())
    bottom.set_ylabel("speed (km/h)")
    bottom.set_xlabel("chainage (km)")
    bottom.set_ylim(0, max(10.0, float(result.speed.max()) * 3.6 * 1.1))
    bottom.grid(alpha=0.3)
    bottom.set_xlim(0, result.chainage[-1] / 1000)
    fig.tight_layout()
    fig.savefig(path, dpi=130, format="png")
    plt.close(fig)


def _route(axes, table: list[Segment], colours: dict[str, str]) -> None:
    """The track, each segment coloured by its band, in metres east and north of the
    start (an equirectangular projection: true to well under 1 % over a city)."""
    lat0 = np.radians(table[0].start_lat)
    origin = table[0].path[0]
    for s in table:
        lon, lat = np.array(s.path).T
        east = np.radians(lon - origin[0]) * 6_371_008.8 * np.cos(lat0) / 1000
        north = np.radians(lat - origin[1]) * 6_371_008.8 / 1000
        axes.plot(east, north, color=colours[s.band], linewidth=3.2,
                  solid_capstyle="butt")
    axes.plot(0, 0, marker="o", color="black", markersize=4)
    axes.annotate("start", (0, 0), textcoords="offset points", xytext=(4, 4), fontsize=8)
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("east (km)")
    axes.set_ylabel("north (km)")
    axes.set_title("route, coloured by band", fontsize=10)
    axes.grid(alpha=0.3)


def add_condition_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the segments (shared with the batch command), each number checked
    finite and within its range (exit 2) by argparse."""
    parser.add_argument("--speed", type=SPEED_TYPE, default=None, metavar="M/S",
                        help="a constant vehicle speed, for logs without GPS or speed")
    parser.add_argument("--segment", type=bounded_float(1.0, MAX_SEGMENT, unit="m"),
                        default=100.0, metavar="M",
                        help="segment length, m (default 100; 10 and 20 are usual too)")
    parser.add_argument("--min-speed", type=bounded_float(0.0, MAX_SPEED, unit="m/s"),
                        default=DEFAULT_MIN_SPEED, metavar="M/S",
                        help="segments where the speed falls below this are flagged "
                             f"low_speed (default {DEFAULT_MIN_SPEED:.3g} m/s, 20 km/h)")
    parser.add_argument("--spacing", type=bounded_float(0.0, MAX_SPACING, low_open=True,
                                                        unit="m"),
                        default=DEFAULT_SPACING, metavar="M",
                        help=f"profile spacing, m (default {DEFAULT_SPACING:g}, at most "
                             f"{MAX_SPACING:g})")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m road_env.runtime.condition", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    parser.add_argument("--gains", required=True, metavar="FILE", help="gain file (JSON)")
    add_log_arguments(parser, "the log's nominal rate (default: its median rate, to the "
                              "nearest Hz when within 1 %%); the gain file runs on it as "
                              "the runtime's --rate does")
    add_condition_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="output directory (made if missing)")
    parser.add_argument("--no-figure", action="store_true", help="skip condition.png")
    parser.add_argument("--quiet", action="store_true", help="no summary on stderr")
    return parser


def read_gains(path: str | os.PathLike) -> GainFile:
    """The gain file, a bad one a usage error (exit 2)."""
    try:
        return read_gain_file(path)
    except OSError as error:
        raise UsageError(f"--gains {path}: cannot read: {error.strerror}") from None
    except ValueError as error:
        raise UsageError(str(error)) from None


def _check(args: argparse.Namespace) -> None:
    """Everything about the files, before anything is read: the outputs are no input,
    however spelled, and can be written."""
    out = check_output_dir("--out", args.out)
    refuse_overwrite([("--out", args.out)] + [("--out", out / name) for name in MAP_FILES],
                     [*log_reads("--input", args.input), *log_reads("--gps", args.gps),
                      ("--gains", args.gains)])
    if not args.no_figure:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UsageError("condition.png needs matplotlib: python -m pip install "
                             "matplotlib, or give --no-figure") from None


def write_map(result: ConditionMap, out: Path, staged: StagedFiles, *, figure: bool = True,
              title: str = "", min_speed: float = DEFAULT_MIN_SPEED) -> list[str]:
    """Stage the map's files of ``out`` (:data:`MAP_FILES`) in ``staged``; their names.
    A figure that cannot be drawn is a :class:`~road_env.cli_support.DataError`."""
    written = ["segments.csv"]
    staged.path(out / "segments.csv").write_text(segments_csv(result.segments),
                                                 encoding="utf-8")
    if result.segments[0].path:
        staged.path(out / "segments.geojson").write_text(
            json.dumps(geojson(result.segments, result.where), allow_nan=False) + "\n",
            encoding="utf-8")
        written.append("segments.geojson")
    profile = np.column_stack([result.chainage, result.profile])
    staged.path(out / "profile.csv").write_text("chainage_m,elevation_m\n" + "".join(
        f"{x:.4f},{z:.6e}\n" for x, z in profile.tolist()), encoding="utf-8")
    written.append("profile.csv")
    if figure:
        try:
            plot(result, staged.path(out / "condition.png"), title, min_speed)
        except OSError:
            raise
        except Exception as error:  # matplotlib's own failures: no partial map
            raise DataError(f"{out / 'condition.png'}: the figure cannot be drawn "
                            f"({type(error).__name__}: {error}); nothing written "
                            "(--no-figure skips it)") from None
        written.append("condition.png")
    return written


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    return run_cli(build_parser(), argv, _main)


def _main(args: argparse.Namespace) -> int:
    _check(args)
    gain_file = read_gains(args.gains)
    with contract_errors():
        result = condition_map(args, gain_file)
    with StagedFiles() as staged:
        written = write_map(result, args.out, staged, figure=not args.no_figure,
                            title=Path(args.input).name, min_speed=args.min_speed)
        staged.commit()  # every file together, once all are written
    if not args.quiet:
        for line in result.summary:
            say(f"road_env.runtime.condition: {line}")
        say(f"road_env.runtime.condition: wrote {', '.join(written)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
