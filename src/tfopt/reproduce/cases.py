"""The paper's cases, built from the scenarios of the examples folder."""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# the examples of a source checkout; an installed package is given its examples folder
EXAMPLES_DIR = Path(__file__).resolve().parents[3] / "examples"
# Fig. 8: the threat found 17.2, 29.46 and 39.79 s into the "approximately 90 second flight"
PAPER_POPUP_TIMES_S = (17.2, 29.46, 39.79)
PAPER_POPUP_FLIGHT_S = 90.0
# the figure files a run writes, in the order drawn (tfopt.reproduce.figures draws them)
FIGURES = ("fig2_terrain.png", "fig3_4_hill_wind.png", "fig5_wind_paths.png",
           "fig6_moving_tangent.png", "fig7_moving_simplified.png", "fig8_popup.png")


@dataclass(frozen=True)
class Case:
    """One scenario to solve: its name in the table and the figure it belongs to."""

    name: str
    figure: str
    scenario: object  # tfopt.Scenario

    @property
    def key(self) -> str:
        return f"{self.figure}: {self.name}"


# --------------------------------------------------------------------------- cases

EXAMPLE_NAMES = ("hill_wind_clockwise", "hill_wind_counterclockwise", "moving_target_tangent",
                 "moving_target_simplified", "jacksboro", "jacksboro_popup")


def check_examples(examples: Path) -> None:
    """Raise FileNotFoundError naming what is missing unless ``examples`` holds the cases."""
    missing = [n for n in EXAMPLE_NAMES if not (Path(examples) / f"{n}.toml").is_file()]
    if missing:
        raise FileNotFoundError(f"{examples}: not tfopt's examples folder (no "
                                f"{', '.join(m + '.toml' for m in missing)}); give the "
                                "examples folder of a source checkout")


def _example(name: str, examples: Path) -> dict:
    return tomllib.loads((Path(examples) / f"{name}.toml").read_text(encoding="utf-8"))


def _scenario(data: dict, source: str, examples: Path):
    from tfopt.scenario import scenario_from_dict

    return scenario_from_dict(data, source, base_dir=examples)


def _with_threats(data: dict, n: int) -> dict:
    d = copy.deepcopy(data)
    d["threats"] = data.get("threats", [])[:n]
    return d


def _static_cases(examples: Path) -> list[Case]:
    cases = [Case(f"{sense} wind", "fig5",
                  _scenario(_example(f"hill_wind_{sense}", examples),
                            f"hill_wind_{sense}.toml", examples))
             for sense in ("clockwise", "counterclockwise")]
    labels = ("path 1 (target only)", "path 2 (+ threat 1)", "path 3 (+ threats 1, 2)")
    for fig, eom in (("fig6", "tangent"), ("fig7", "simplified")):
        data = _example(f"moving_target_{eom}", examples)
        cases += [Case(f"moving target, {label}", fig,
                       _scenario(_with_threats(data, n), f"moving_target_{eom}.toml",
                                 examples))
                  for n, label in enumerate(labels)]
    popup = _example("jacksboro_popup", examples)
    cases.append(Case("Jacksboro, original (threat unknown)", "fig8",
                      _scenario(_with_threats(popup, 0), "jacksboro_popup.toml", examples)))
    return cases


def popup_times(original_final_time_s: float) -> list[float]:
    """Discovery times: the paper's, scaled from its ~90 s flight to this one's length."""
    scale = (original_final_time_s / PAPER_POPUP_FLIGHT_S
             if math.isfinite(original_final_time_s) else 1.0)
    return [t * scale for t in PAPER_POPUP_TIMES_S]


def _popup_cases(original_final_time_s: float, examples: Path) -> list[Case]:
    data = _example("jacksboro_popup", examples)
    cases = []
    for tp in popup_times(original_final_time_s):
        d = copy.deepcopy(data)
        for th in d["threats"]:
            th["appears_at"] = round(tp, 2)
        cases.append(Case(f"Jacksboro, threat found at {tp:.2f} s", "fig8",
                          _scenario(d, "jacksboro_popup.toml", examples)))
    return cases


def closest_approach(traj: dict, threat) -> tuple[float, float, float, float]:
    """``(t, x, y, distance)``: where the path comes closest to the threat's moving centre at
    the same instant (exact on the piecewise-linear path between trajectory samples)."""
    t, x, y = (np.asarray(traj[k], dtype=float) for k in ("t", "x", "y"))
    cx, cy = threat.position(t)
    rel = np.column_stack([x - cx, y - cy])
    d = np.diff(rel, axis=0)
    dd = np.einsum("ij,ij->i", d, d)
    s = np.clip(-np.einsum("ij,ij->i", rel[:-1], d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    gap = np.hypot(*(rel[:-1] + s[:, None] * d).T)
    k = int(np.argmin(gap))
    tk = t[k] + s[k] * (t[k + 1] - t[k])
    return (float(tk), float(np.interp(tk, t, x)), float(np.interp(tk, t, y)),
            float(gap[k]))
