"""Tuning both methods on the same budget (issue 24): a seeded search on tuning seeds only.

Both methods have free settings that the paper (MPC-Graph) or notebook 10 (the trajectory
baseline, which borrowed MPC-Graph's) fixed by hand.  To compare them fairly, each is tuned the
way its users would tune it, with the same number of closed-loop runs, by *successive halving*
(Jamieson and Talwalkar 2016; the inner loop of Li et al.'s Hyperband, 2018) over candidates
drawn by a seeded Latin hypercube in the method's space (:data:`SPACES`), the untuned settings
always among them:

* round 0: ``n0`` candidates (the scenario's own settings first, then ``n0 - 1`` drawn), each
  run on the first ``r0`` tuning seeds;
* round ``i``: the best ``1 / eta`` of round ``i - 1`` (at least one) go on to ``r0 eta^i``
  seeds (their earlier runs are kept: each candidate is a study that resumes);
* the best of the last round is the tuned setting.

*Best* is the most runs that reach the goal; ties go to the lower median control effort of the
successful runs, then to the lower candidate number (the untuned settings first).  The budget is
exact (:func:`budget`), so both methods get the same.  Why not a grid or a Bayesian search: the
score is a binomial count over a few dozen noisy runs, whose noise swamps the smooth surrogate a
Bayesian search relies on, and a grid over four or five settings is too coarse at any budget we
can afford; successive halving spends the runs where they separate candidates, and is short
enough to check by reading (``docs/decisions.md``, "Tuning both methods").

Seeds: run ``i`` of every candidate uses noise seed :data:`TUNING_SEED_BASE` ``+ i`` (20 000
on).  The reported studies use seeds 0-999 and the held-out block from 10 000 on, which no tuning
touches; ``tuning.json`` records every candidate's seeds so that this can be checked.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, MpcGraphError
from .files import write_json_atomic
from .montecarlo import StudyConfig, read_results, run_many
from .scenarios import Scenario

__all__ = [
    "TUNING_SEED_BASE",
    "Knob",
    "SPACES",
    "TuningSettings",
    "budget",
    "candidate_values",
    "apply_values",
    "tune",
    "tuned_scenario",
]

#: First noise seed of the tuning runs: below it lie the reported seeds (0-999) and the
#: held-out block (10 000 on).
TUNING_SEED_BASE = 20_000


@dataclass(frozen=True)
class Knob:
    """One free setting of a method and the range it is searched over.

    Attributes
    ----------
    name : str
        Its name in :data:`SPACES` and in ``tuning.json``.
    low, high : float
        The range (in ``unit``).
    unit : str
        Its unit.
    log : bool
        Searched uniformly in ``log`` (weights) rather than linearly.
    integer : bool
        Rounded to an integer (a horizon in steps).
    doc : str
        Where it goes in the scenario.
    """

    name: str
    low: float
    high: float
    unit: str
    log: bool = False
    integer: bool = False
    doc: str = ""

    def value(self, u: float) -> float | int:
        """The setting at position ``u`` in [0, 1] of the range.

        Parameters
        ----------
        u : float
            Position in the range (0: ``low``, 1: ``high``).

        Returns
        -------
        float or int
        """
        v = self.low * (self.high / self.low) ** u if self.log else self.low + u * (self.high - self.low)
        return int(round(v)) if self.integer else float(v)


_POS = Knob("position_weight", 0.3, 10.0, "1/m^2", log=True, doc="Q_x = Q_y")
_HEAD = Knob("heading_weight", 0.1, 10.0, "1/rad^2", log=True, doc="Q_psi")

#: The free settings of each method.  The trajectory baseline: its tracking NMPC's position and
#: heading weights and horizon (``Scenario.tracking``), the margin by which the route's boxes are
#: shrunk before its path is planned (the vessel's half beam plus a clearance;
#: ``TrajectoryConfig.box_margin``) and its re-plan threshold (``replan_error``).  MPC-Graph: its
#: NMPC's position, heading and velocity weights and the rectangle margin (``MPCConfig.Q``,
#: ``margin[0]``); its horizon and terminal ingredients stay the paper's.
SPACES: dict[str, tuple[Knob, ...]] = {
    "trajectory": (
        _POS,
        _HEAD,
        Knob("horizon", 10, 60, "steps", integer=True, doc="tracking NMPC horizon N"),
        Knob("box_margin", 0.0, 0.8, "m", doc="boxes shrunk by this before the path is planned"),
        Knob("replan_error", 0.25, 2.0, "m", log=True, doc="re-plan when this far from the reference"),
    ),
    "mpc-graph": (
        _POS,
        _HEAD,
        Knob("velocity_weight", 0.01, 1.0, "s^2/m^2", log=True, doc="Q_u = Q_v = Q_r"),
        Knob("margin", 0.0, 0.6, "m", doc="rectangle margin of the NMPC"),
    ),
}


@dataclass(frozen=True)
class TuningSettings:
    """The search's size and where it runs.

    Attributes
    ----------
    snr : float
        Thrust-noise SNR of the tuning runs (issue 24: 0.5).
    n0 : int
        Candidates of round 0 (the untuned settings included).
    r0 : int
        Runs per candidate in round 0.
    eta : int
        Each round keeps the best ``1 / eta`` and runs them on ``eta`` times as many seeds.
    rounds : int
        Rounds (the last one's best is the tuned setting).
    seed : int
        Seed of the Latin hypercube that draws the candidates.
    workers : int or None
        Local worker processes of each candidate's study (default: all cores).
    """

    snr: float = 0.5
    n0: int = 9
    r0: int = 12
    eta: int = 3
    rounds: int = 2
    seed: int = 0
    workers: int | None = None

    def validate(self) -> None:
        """Raise :class:`ConfigError` for a search that cannot run."""
        for name in ("n0", "r0", "eta", "rounds"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ConfigError(f"{name} must be a positive integer, got {v!r}", arguments=(name,))
        if not (math.isfinite(self.snr) and self.snr > 0):
            raise ConfigError(f"snr must be a positive number, got {self.snr!r}", arguments=("snr",))


def _kept(settings: TuningSettings, i: int) -> int:
    """Candidates in round ``i``."""
    return max(1, settings.n0 // settings.eta**i)


def budget(settings: TuningSettings) -> int:
    """Closed-loop runs the whole search costs (the same for both methods).

    Parameters
    ----------
    settings : TuningSettings
        The search.

    Returns
    -------
    int
        ``sum_i kept_i (r_i - r_{i-1})`` with ``r_i = r0 eta^i`` runs per candidate in round i.
    """
    total, before = 0, 0
    for i in range(settings.rounds):
        r = settings.r0 * settings.eta**i
        total += _kept(settings, i) * (r - before)
        before = r
    return total


def candidate_values(scenario: Scenario, method: str, settings: TuningSettings) -> list[dict[str, Any]]:
    """Round 0's candidates: the scenario's own settings, then Latin-hypercube draws.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its settings are candidate 0).
    method : str
        ``"mpc-graph"`` or ``"trajectory"`` (:data:`SPACES`).
    settings : TuningSettings
        ``n0`` and ``seed``.

    Returns
    -------
    list of dict
        Knob name -> value, ``n0`` of them; the same seed gives the same list.
    """
    from scipy.stats import qmc

    space = _space(method)
    out = [_current(scenario, method)]
    if settings.n0 > 1:
        u = qmc.LatinHypercube(d=len(space), seed=np.random.default_rng([settings.seed, 0x70E])).random(settings.n0 - 1)
        out += [{k.name: k.value(float(x)) for k, x in zip(space, row)} for row in u]
    return out


def _space(method: str) -> tuple[Knob, ...]:
    try:
        return SPACES[method]
    except KeyError:
        raise ConfigError(f"unknown method {method!r} (choose from {', '.join(SPACES)})") from None


def _current(sc: Scenario, method: str) -> dict[str, Any]:
    """The scenario's own values of a method's knobs."""
    if method == "trajectory":
        t = sc.tracking or sc.mpc
        bm = sc.trajectory.box_margin if sc.trajectory.box_margin is not None else sc.mpc.margin[0]
        re = sc.trajectory.replan_error
        return {
            "position_weight": float(t.Q[0]),
            "heading_weight": float(t.Q[2]),
            "horizon": int(t.horizon),
            "box_margin": float(bm),
            "replan_error": None if re is None else float(re),
        }
    _space(method)
    return {
        "position_weight": float(sc.mpc.Q[0]),
        "heading_weight": float(sc.mpc.Q[2]),
        "velocity_weight": float(sc.mpc.Q[3]),
        "margin": float(sc.mpc.margin[0]),
    }


def apply_values(scenario: Scenario, method: str, values: dict[str, Any]) -> Scenario:
    """The scenario with a method's knobs set.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    method : str
        ``"mpc-graph"`` (its ``mpc``) or ``"trajectory"`` (its ``tracking`` and ``trajectory``).
    values : dict
        Knob name -> value (:data:`SPACES`); a ``replan_error`` of ``None`` is "never".

    Returns
    -------
    Scenario
    """
    v = values
    if method == "trajectory":
        base = scenario.tracking or scenario.mpc
        q = (v["position_weight"], v["position_weight"], v["heading_weight"], *base.Q[3:])
        re = None if v["replan_error"] is None else float(v["replan_error"])
        return replace(
            scenario,
            tracking=replace(base, Q=tuple(float(x) for x in q), horizon=int(v["horizon"])),
            trajectory=replace(scenario.trajectory, box_margin=float(v["box_margin"]), replan_error=re),
        )
    _space(method)
    m = scenario.mpc
    q = (v["position_weight"], v["position_weight"], v["heading_weight"], *(v["velocity_weight"],) * 3)
    return replace(scenario, mpc=replace(m, Q=tuple(float(x) for x in q), margin=(float(v["margin"]), *m.margin[1:])))


def _score(folder: Path, runs: int) -> dict[str, Any]:
    """A candidate's score on its first ``runs`` tuning seeds (a resumed search may find more on
    disk): runs, successes, median effort (N^2 s; ``None``: no success) and seed range."""
    rows = [r for r in read_results(folder / "results.csv") if r["seed"] < TUNING_SEED_BASE + runs]
    ok = [r for r in rows if r["success"]]
    seeds = sorted(int(r["seed"]) for r in rows)
    return {
        "runs": len(rows),
        "successes": len(ok),
        "effort_median_N2s": float(np.median([r["effort_N2s"] for r in ok])) if ok else None,
        "seed_range": [seeds[0], seeds[-1]],
    }


def tune(scenario: Scenario, method: str, out: str | Path, settings: TuningSettings | None = None) -> dict[str, Any]:
    """Tune a method on a scenario by successive halving; resumes where a search was stopped.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its settings are candidate 0).
    method : str
        ``"mpc-graph"`` or ``"trajectory"``.
    out : str or pathlib.Path
        Folder of the search: one study per candidate (``cand_NN/``, seeds from
        :data:`TUNING_SEED_BASE`) and ``tuning.json``, rewritten after every round.
    settings : TuningSettings, optional
        The search's size (default :class:`TuningSettings`).

    Returns
    -------
    dict
        What ``tuning.json`` holds: the settings, the space, the budget, every candidate (its
        values, rounds, runs, successes, median effort, seed range, ``wall_s``: its study's wall
        time in s added up over the invocations that ran it), ``wall_s`` (what the search cost:
        the sum of the candidates', which a read-back keeps), ``round_wall_s`` (the wall time of
        each round of this invocation), and ``best`` (its number, values, and the tuned
        scenario's ``mpc`` / ``tracking`` / ``trajectory`` as text).
    """
    settings = settings or TuningSettings()
    settings.validate()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    values = candidate_values(scenario, method, settings)
    cands = [{"id": i, "values": v, "rounds": 0} for i, v in enumerate(values)]
    alive = list(range(len(cands)))
    record: dict[str, Any] = {
        "scenario": scenario.name,
        "method": method,
        "settings": asdict(settings),
        "space": [asdict(k) for k in _space(method)],
        "budget_runs": budget(settings),
        "seed_base": TUNING_SEED_BASE,
        "candidates": cands,
        "round_wall_s": [],
    }
    for i in range(settings.rounds):
        runs = settings.r0 * settings.eta**i
        t0 = time.perf_counter()
        for c in alive:
            sc = scenario if c == 0 else apply_values(scenario, method, cands[c]["values"])
            cfg = StudyConfig(sc, snr=settings.snr, seed_base=TUNING_SEED_BASE, method=method)
            folder = out / f"cand_{c:02d}"
            done = folder / "results.csv"
            have = len(read_results(done)) if done.exists() else 0  # a resumed search: later rounds' runs
            try:
                summ = run_many(cfg, max(runs, have), folder, workers=settings.workers, progress=False, record="none")
            except MpcGraphError as exc:  # settings the planner refuses (e.g. a margin wider than the goal)
                cands[c].update(rounds=i + 1, runs=0, successes=0, effort_median_N2s=None, refused=str(exc))
                continue
            # the study's own wall time, added up over the invocations that ran its runs
            cands[c].update(rounds=i + 1, wall_s=float(summ["wall_s"]), **_score(folder, runs))
        record["round_wall_s"].append(time.perf_counter() - t0)
        record["wall_s"] = sum(cands[c].get("wall_s", 0.0) for c in range(len(cands)))
        alive.sort(key=lambda c: (-cands[c]["successes"], _none_last(cands[c]["effort_median_N2s"]), c))
        if i + 1 < settings.rounds:
            alive = alive[: _kept(settings, i + 1)]
        write_json_atomic(out / "tuning.json", record)
    best = alive[0]
    record["best"] = {"id": best, "values": cands[best]["values"]}
    tuned = tuned_scenario(scenario, method, record)
    record["best"] = {
        "id": best,
        "values": cands[best]["values"],
        "successes": cands[best]["successes"],
        "runs": cands[best]["runs"],
        "mpc": repr(tuned.mpc),
        "tracking": repr(tuned.tracking),
        "trajectory": repr(tuned.trajectory),
    }
    write_json_atomic(out / "tuning.json", record)
    return record


def _none_last(x: float | None) -> float:
    return math.inf if x is None else x


def tuned_scenario(scenario: Scenario, method: str, record: dict[str, Any]) -> Scenario:
    """The scenario with a search's best settings (itself when the untuned settings won).

    Parameters
    ----------
    scenario : Scenario
        The scenario the search ran on.
    method : str
        ``"mpc-graph"`` or ``"trajectory"``.
    record : dict
        What :func:`tune` returned (or ``tuning.json``).

    Returns
    -------
    Scenario
    """
    best = record["best"]
    return scenario if best["id"] == 0 else apply_values(scenario, method, best["values"])
