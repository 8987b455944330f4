"""Robustness studies: the Monte Carlo success rate over noise levels and noise-model readings.

The paper runs one noise level (SNR = 1).  A rate of 100 % there says only that the noise is
too weak to matter; the *curve* of the rate against the SNR says where the controller breaks.
Each point of a curve is one :func:`~mpcgraph_lib.montecarlo.run_many` study (seeded, resumable,
in its own folder), so a sweep that is stopped resumes where it stopped.

A :class:`NoiseReading` is one interpretation of the paper's "SNR = 1": the SNR in dB or linear,
the noise power pooled over the thrusters or per thruster, and how long a draw is held (see
:class:`~mpcgraph_lib.simulate.ActuatorNoise`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .montecarlo import StudyConfig, rate_text, run_many, wilson_interval
from .scenarios import Scenario
from .tracking import check_method

__all__ = [
    "CURVE_SNRS",
    "RUNS_PER_POINT",
    "NoiseReading",
    "READINGS",
    "SweepPoint",
    "sweep",
    "snr_table",
    "rate_cell",
    "crossing_snr",
]


#: The SNR values (linear power ratios) of the robustness curves in notebook 08, the paper's
#: SNR = 1 first, down to noise at which fewer than half of the runs should arrive (notebook 08
#: checks that they do, in full mode).  Notebook 10 compares the two
#: methods at the first four, reading notebook 08's MPC-Graph studies back.
CURVE_SNRS: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.03, 0.01)

#: Runs per point of the curves (noise seeds 0..199 at every point), in notebooks 08 and 10.
RUNS_PER_POINT = 200


@dataclass(frozen=True)
class NoiseReading:
    """One reading of the paper's noise model.

    Attributes
    ----------
    name : str
        Short label (used in folder names and tables).
    snr_db : bool
        Read the SNR in dB (MATLAB ``awgn``) instead of as a linear power ratio.
    power : str
        ``"pooled"`` or ``"per-thruster"`` noise power.
    hold : int
        Control intervals one draw is held for.
    """

    name: str
    snr_db: bool = False
    power: str = "pooled"
    hold: int = 1

    def scenario(self, base: Scenario) -> Scenario:
        """The scenario with this reading's noise model.

        Parameters
        ----------
        base : Scenario

        Returns
        -------
        Scenario
        """
        return dataclasses.replace(base, noise_power=self.power, noise_hold=self.hold)


#: The readings compared in notebook 08: ours (linear, pooled, one sample), the SNR in dB, the
#: power per thruster, and a draw held for 5 control intervals (0.5 s on the arena, 1.25 s in
#: Pearl Harbor).
READINGS: dict[str, NoiseReading] = {
    r.name: r
    for r in (
        NoiseReading("linear"),
        NoiseReading("dB", snr_db=True),
        NoiseReading("per-thruster", power="per-thruster"),
        NoiseReading("hold-5", hold=5),
    )
}


@dataclass(frozen=True)
class SweepPoint:
    """The outcome of one study of a sweep.

    Attributes
    ----------
    scenario : str
        Scenario name.
    reading : str
        :class:`NoiseReading` name.
    snr : float
        The SNR as given (linear, or dB for a dB reading).
    successes, runs : int
        Runs that reached the goal, runs.
    wilson95 : tuple of float
        95 % Wilson score interval of the success rate.
    reasons : dict
        Count of runs by outcome (``goal``, ``collision``, ...).
    out : pathlib.Path
        The study's folder (``results.csv``, ``summary.json``).
    method : str
        ``"mpc-graph"`` or ``"trajectory"`` (:data:`~mpcgraph_lib.tracking.METHODS`).
    """

    scenario: str
    reading: str
    snr: float
    successes: int
    runs: int
    wilson95: tuple[float, float]
    reasons: dict[str, int]
    out: Path
    method: str = "mpc-graph"

    @property
    def rate(self) -> float:
        """Success rate (0..1)."""
        return self.successes / self.runs


def sweep(
    scenario: Scenario,
    snrs: Iterable[float],
    runs: int,
    out: str | Path,
    reading: NoiseReading = READINGS["linear"],
    seed_base: int = 0,
    workers: int | None = None,
    force: bool = False,
    progress: bool = False,
    method: str = "mpc-graph",
) -> list[SweepPoint]:
    """Run (or resume) one study per SNR value and collect the success rates.

    A point is one folder, whoever asks for it: notebook 10 asks for the MPC-Graph points that
    notebook 08 ran (same scenario, SNR, seeds and noise model) and reads them back.

    Parameters
    ----------
    scenario : Scenario
        The mission (its graph is the same for every point).
    snrs : iterable of float
        Noise levels (linear power ratios, or dB for a dB reading).
    runs : int
        Runs per point (noise seeds ``seed_base .. seed_base + runs - 1`` at every point).
    out : str or pathlib.Path
        Root folder; point ``snr`` goes to ``out/<scenario>/<reading>/snr_<snr>`` (MPC-Graph) or
        ``out/<scenario>/<reading>-<method>/snr_<snr>`` (another method).
    reading : NoiseReading, optional
        Noise model (default: linear SNR, pooled power, one-sample hold).
    seed_base : int, optional
        First noise seed.
    workers : int, optional
        Local worker processes per study (default: all cores).
    force : bool, optional
        Discard a study in a point's folder that has other settings.
    progress : bool, optional
        Draw each study's progress line on stderr.
    method : str, optional
        ``"mpc-graph"`` (default) or ``"trajectory"`` (the tracking baseline).

    Returns
    -------
    list of SweepPoint
        In the order of ``snrs``.

    Raises
    ------
    ConfigError
        An unknown ``method``, or what :func:`~mpcgraph_lib.montecarlo.run_many` refuses.
    """
    sc = reading.scenario(scenario)
    method = check_method(method)
    label = reading.name if method == "mpc-graph" else f"{reading.name}-{method}"
    points = []
    for snr in snrs:
        folder = Path(out) / scenario.name / label / f"snr_{snr:g}"
        cfg = StudyConfig(sc, snr=float(snr), snr_db=reading.snr_db, seed_base=seed_base, method=method)
        s = run_many(cfg, runs, folder, workers=workers, progress=progress, force=force)
        points.append(
            SweepPoint(
                scenario=scenario.name,
                reading=reading.name,
                snr=float(snr),
                successes=int(s["successes"]),
                runs=int(s["runs"]),
                wilson95=wilson_interval(int(s["successes"]), int(s["runs"])),
                reasons=dict(s["reasons"]),
                out=folder,
                method=method,
            )
        )
    return points


def rate_cell(p: SweepPoint) -> str:
    """One table cell: ``successes/runs = rate % [95 % Wilson]`` and the failure reasons.

    Parameters
    ----------
    p : SweepPoint

    Returns
    -------
    str
    """
    fails = ", ".join(f"{r} {c}" for r, c in sorted(p.reasons.items()) if r != "goal")
    return rate_text(p.successes, p.runs) + (f" ({fails})" if fails else "")


def snr_table(curves: dict[str, Sequence[SweepPoint]]) -> str:
    """A markdown table with one row per SNR value and one column per curve.

    Parameters
    ----------
    curves : dict
        Column label -> the points of one sweep.

    Returns
    -------
    str
        Rows sorted by decreasing SNR; a cell gives ``successes/runs = rate [95 % Wilson]`` and
        the failure reasons (empty where a curve has no point at that SNR).
    """
    snrs = sorted({p.snr for pts in curves.values() for p in pts}, reverse=True)
    by: dict[tuple[str, float], Any] = {(k, p.snr): p for k, pts in curves.items() for p in pts}
    lines = ["| SNR | " + " | ".join(curves) + " |", "|---:|" + "---|" * len(curves)]
    for snr in snrs:
        cells = [rate_cell(by[(k, snr)]) if (k, snr) in by else "" for k in curves]
        lines.append(f"| {snr:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def crossing_snr(points: Sequence[SweepPoint], level: float) -> float | None:
    """The SNR at which a curve's success rate first falls below a level, going to more noise.

    Between the last point at or above ``level`` and the first one below it, the rate is
    interpolated linearly in ``log(SNR)``.

    Parameters
    ----------
    points : sequence of SweepPoint
        One sweep (any order; SNRs as linear power ratios).
    level : float
        Success rate in 0..1.

    Returns
    -------
    float or None
        The interpolated SNR; the largest SNR if the rate is already below ``level`` there;
        ``None`` if it never falls below ``level`` on the curve.
    """
    pts = sorted(points, key=lambda p: -p.snr)
    for i, p in enumerate(pts):
        if p.rate < level:
            if i == 0:
                return p.snr
            a = pts[i - 1]
            f = (a.rate - level) / (a.rate - p.rate)
            return math.exp(math.log(a.snr) + f * (math.log(p.snr) - math.log(a.snr)))
    return None
