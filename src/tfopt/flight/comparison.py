"""The paper's future work, done: its plans flown in a flight simulator, both EOMs compared.

:func:`compare` solves each case with the tangent-plane and with the simplified equations of
motion, flies every plan closed-loop in JSBSim (:func:`tfopt.flight.fly`) and tabulates how it
was flown (tracking errors, minimum clearance over the raw DEM, flown J against planned), and
what the limits cost: J under a bank limit (:mod:`tfopt.flight.bank`) and the clearance a
climb limit gives away (the vertical profile's mean height above the set clearance).

Cases (:data:`CASES`): the paper's single hill, the hill in a clockwise circulating wind, the
moving target with two moving threats, and the Jacksboro DEM flown at 45 m/s (the c172x's
cruise is 54 m/s; the example's 60 m/s is beyond it and ``tfopt fly`` refuses it) with a
vertical profile (clearance 60 m, at least 30 m, climb 5 deg (3.9 m/s, within the c172x's
4.7 m/s there), dive 8 deg, load factor 0.5-1.5).
``tfopt flight-table OUTDIR`` writes ``flight_table.md`` and ``flight_table.csv``.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from tfopt.io import write_text_atomic

BANK_LIMIT_DEG = 15.0  # the bank limit whose cost the table reports
JACKSBORO_LIMITS = {"speed": 45.0, "clearance": 60.0, "min_clearance": 30.0,
                    "max_climb_deg": 5.0, "max_dive_deg": 8.0, "load_factor": [0.5, 1.5]}
TABLES = ("flight_table.md", "flight_table.csv")
COLUMNS = ("case", "eom", "planned_J", "flown_J", "planned_time_s", "flown_time_s",
           "cross_track_rms_m", "cross_track_max_m", "altitude_error_rms_m", "min_agl_m",
           "max_bank_deg", "bank_limited_J", "bank_limit_cost", "outcome", "flags")


@dataclass(frozen=True)
class Case:
    name: str
    example: str
    vehicle: dict  # replaced keys of [vehicle]


CASES = (
    Case("single hill", "hill", {}),
    Case("hill, clockwise wind", "hill_wind_clockwise", {}),
    Case("moving target + 2 moving threats", "moving_target_tangent", {}),
    Case("Jacksboro DEM, 45 m/s, vertical limits", "jacksboro", JACKSBORO_LIMITS),
)


def _scenario(case: Case, eom: str, examples: Path):
    from tfopt.scenario import scenario_from_dict

    path = Path(examples) / f"{case.example}.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    data["vehicle"] = {**data["vehicle"], **case.vehicle, "eom": eom}
    return scenario_from_dict(data, str(path), base_dir=path.parent)


def _row(case: Case, eom: str, examples: Path, aircraft: str) -> dict:
    import tfopt
    from tfopt.flight import FlightError, FlightPlan, fly
    from tfopt.flight.bank import bank_limited

    sc = _scenario(case, eom, examples)
    result = tfopt.solve(sc)
    row = {"case": case.name, "eom": eom, "planned_J": result.cost,
           "planned_time_s": result.final_time}
    try:
        flight = fly(FlightPlan.from_result(result), aircraft)
        s = flight.summary
        row.update(flown_J=s["flown_cost"], flown_time_s=s["flown_time_s"],
                   cross_track_rms_m=s["cross_track_rms_m"],
                   cross_track_max_m=s["cross_track_max_m"],
                   altitude_error_rms_m=s["altitude_error_rms_m"], min_agl_m=s["min_agl_m"],
                   max_bank_deg=s["max_bank_deg"], outcome=s["outcome"],
                   flags="; ".join(s["flags"]))
    except FlightError as err:
        row.update(outcome="refused", flags=str(err))
    if len(result.plans) == 1:
        b = bank_limited(sc, result, BANK_LIMIT_DEG)
        row.update(bank_limited_J=b.cost if b.success else math.nan,
                   bank_limit_cost=b.limit_cost if b.success else math.nan)
    return row


def compare(outdir, examples, cases=CASES, aircraft: str = "c172x") -> list[dict]:
    """Solve, fly and tabulate every case with both EOMs; writes :data:`TABLES` into
    ``outdir`` (atomically each) and returns the rows (keys :data:`COLUMNS`)."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    rows = [_row(case, eom, examples, aircraft) for case in cases
            for eom in ("tangent", "simplified")]
    _write(rows, outdir, aircraft, time.perf_counter() - clock)
    return rows


def _fmt(v, spec=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return format(v, spec) if isinstance(v, float) else str(v)


def _write(rows, outdir: Path, aircraft: str, wall_s: float) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in COLUMNS})
    write_text_atomic(outdir / "flight_table.csv", buf.getvalue())
    head = ("| case | EOM | J planned | J flown | time planned / flown (s) | cross-track rms / "
            "max (m) | altitude error rms (m) | min AGL over raw DEM (m) | max bank (deg) | "
            f"J at {BANK_LIMIT_DEG:g} deg bank (cost) | outcome |")
    lines = [f"Plans flown closed-loop in JSBSim ({aircraft}), made by `tfopt flight-table` "
             f"in {wall_s:.0f} s. Lengths in m whatever the scenario's units; J in the "
             "scenario's.", "", head, "|" + "---|" * 11]
    for r in rows:
        times = f"{_fmt(r.get('planned_time_s'), '.1f')} / {_fmt(r.get('flown_time_s'), '.1f')}"
        track = f"{_fmt(r.get('cross_track_rms_m'), '.2f')} / " \
                f"{_fmt(r.get('cross_track_max_m'), '.2f')}"
        bank = (f"{_fmt(r.get('bank_limited_J'))} ({_fmt(r.get('bank_limit_cost'), '+.3g')})"
                if r.get("bank_limited_J") is not None else "")
        outcome = r.get("outcome", "") + (f": {r['flags']}" if r.get("flags") else "")
        lines.append(f"| {r['case']} | {r['eom']} | {_fmt(r['planned_J'])} | "
                     f"{_fmt(r.get('flown_J'))} | {times} | {track} | "
                     f"{_fmt(r.get('altitude_error_rms_m'), '.2f')} | "
                     f"{_fmt(r.get('min_agl_m'), '.1f')} | {_fmt(r.get('max_bank_deg'), '.1f')}"
                     f" | {bank} | {outcome} |")
    write_text_atomic(outdir / "flight_table.md", "\n".join(lines) + "\n")
