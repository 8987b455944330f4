"""The analysis of a Monte Carlo study under thrust noise (notebooks 05 and 07; Fig. 8 and Fig. 10).

One function, :func:`analyse_study`, runs (or resumes, or reads) the study of a prepared mission
with :func:`~mpcgraph_lib.montecarlo.run_many`, re-runs the noise-free run and one noisy run of
the study in this process, re-draws that run's noise, and draws the three panels of the paper's
figure.  It returns a :class:`StudyAnalysis`: the numbers (for a notebook's checks), the
Markdown tables and the summary paragraph, and the figures.  Nothing in it is typed in: every
number is read from the study's files or computed from the runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import montecarlo
from .errors import ConfigError
from .noise import ActuatorNoise
from .simulate import OUTCOMES, Mission, Run, path_deviation, run_mission

__all__ = [
    "StudyAnalysis",
    "NoiseStatistics",
    "analyse_study",
    "settings_table",
    "noise_samples",
    "noise_statistics",
    "force_window",
    "PairedOutcomes",
    "paired_outcomes",
    "failures_table",
    "recordings_overview",
]


@dataclass(frozen=True)
class NoiseStatistics:
    """What noise a run received (before and after saturation).

    Attributes
    ----------
    W : (K, m) ndarray
        The noise samples ``w_k`` in N, re-drawn as :meth:`ActuatorNoise.process` draws them.
    replayed : bool
        Whether ``sat(F_cmd + W)`` reproduces the logged applied forces bit for bit.
    ratio_pre : float
        ``sum |w_k|^2 / sum |F_cmd,k|^2`` over the run (target ``1 / SNR``).
    ratio_pre_mean : float
        The mean of the same ratio per step.
    ratio_post : float
        ``sum (F_applied - F_cmd)^2 / sum F_cmd^2``: the disturbance after saturation.
    clipped : float
        Share of the applied force values at the saturation limit.
    """

    W: np.ndarray
    replayed: bool
    ratio_pre: float
    ratio_pre_mean: float
    ratio_post: float
    clipped: float


def noise_samples(run: Run, noise: ActuatorNoise) -> np.ndarray:
    """The noise samples ``w_k`` (N) a noisy run received, re-drawn from its seed.

    Parameters
    ----------
    run : Run
        A noisy run (its ``seed`` and commanded forces ``F_cmd`` in N).
    noise : ActuatorNoise
        The noise it ran with.

    Returns
    -------
    (K, m) ndarray
        ``sigma(F_cmd,k) z_k`` with the unit draws ``z_k`` of :meth:`ActuatorNoise.process`.
    """
    rng = np.random.default_rng(run.seed)
    W = np.zeros_like(run.F_cmd)
    z = None
    for k, F in enumerate(run.F_cmd):
        if k % noise.hold == 0:
            z = rng.standard_normal(F.shape)
        W[k] = noise.sigma(F) * z
    return W


def noise_statistics(run: Run, noise: ActuatorNoise) -> NoiseStatistics:
    """The noise before and after saturation of a noisy run (see :class:`NoiseStatistics`).

    Parameters
    ----------
    run : Run
        A noisy run.
    noise : ActuatorNoise
        The noise it ran with.

    Returns
    -------
    NoiseStatistics
    """
    W = noise_samples(run, noise)
    replayed = np.clip(run.F_cmd + W, -noise.saturation, noise.saturation)
    P_sig = float(np.sum(run.F_cmd**2))
    per_step = np.sum(W**2, axis=1) / np.maximum(np.sum(run.F_cmd**2, axis=1), 1e-300)
    return NoiseStatistics(
        W=W,
        replayed=bool(np.array_equal(replayed, run.F_applied)),
        ratio_pre=float(np.sum(W**2)) / P_sig,
        ratio_pre_mean=float(np.mean(per_step)),
        ratio_post=float(np.sum((run.F_applied - run.F_cmd) ** 2)) / P_sig,
        clipped=float(np.mean(np.abs(run.F_applied) >= noise.saturation)),
    )


@dataclass
class StudyAnalysis:
    """A Monte Carlo study with its noise-free run, one noisy run, tables and figures.

    Attributes
    ----------
    mission : Mission
    noise : ActuatorNoise
    paper : tuple of int
        The paper's ``(successes, runs)``.
    summary : dict
        The study's ``summary.json``.
    rows : list of dict
        ``results.csv``, one row per seed.
    paths : dict
        Seed -> decimated path, (n, 2) positions in m.
    study_s : float
        Wall time of the study in this process in s (0 when it was only read).
    nominal, noisy : Run
        The noise-free run and the noisy run of seed ``noisy_seed``, simulated here.
    noisy_seed : int
    noise_stats : NoiseStatistics
        What noise the noisy run received.
    reasons : dict
        Outcome -> number of runs, over :data:`~mpcgraph_lib.simulate.OUTCOMES`.
    tables : dict
        Markdown tables: ``"settings"`` (:func:`settings_table`), ``"outcomes"``, ``"noise"``.
    text : str
        The summary paragraph (Markdown).
    figures : dict
        ``"a"`` trajectories, ``"b"`` noisy against noise-free, ``"c"`` forces (matplotlib figures).
    """

    mission: Mission
    noise: ActuatorNoise
    paper: tuple[int, int]
    summary: dict[str, Any]
    rows: list[dict[str, Any]]
    paths: dict[int, np.ndarray]
    study_s: float
    nominal: Run
    noisy: Run
    noisy_seed: int
    noise_stats: NoiseStatistics
    reasons: dict[str, int]
    tables: dict[str, str] = field(default_factory=dict)
    text: str = ""
    figures: dict[str, Any] = field(default_factory=dict)

    @property
    def wilson_paper(self) -> tuple[float, float]:
        """The 95 % Wilson interval of the paper's count."""
        return montecarlo.wilson_interval(*self.paper)


def analyse_study(
    mission: Mission,
    noise: ActuatorNoise,
    runs: int,
    out: str | Path,
    paper: tuple[int, int],
    *,
    noisy_seed: int = 0,
    force: bool = False,
    paper_section: str = "",
    progress: bool = False,
) -> StudyAnalysis:
    """Run (or resume, or read) a study and analyse it: outcomes, one noisy run, its noise, Fig. (a)-(c).

    Parameters
    ----------
    mission : Mission
        The prepared scenario (the same graph for every run).
    noise : ActuatorNoise
        The thrust noise of the noisy runs (its ``snr`` is the study's).
    runs : int
        Number of runs (noise seeds ``0 .. runs - 1``).
    out : str or pathlib.Path
        Study folder (see :func:`~mpcgraph_lib.montecarlo.run_many`).
    paper : (2,) tuple of int
        The paper's ``(successes, runs)``.
    noisy_seed : int, optional
        Seed of the noisy run shown in panels (b) and (c).
    force : bool, optional
        Discard a study in ``out`` whose settings differ.
    paper_section : str, optional
        Where the paper reports its count (for the text), e.g. ``"Sec. V.A.2"``.
    progress : bool, optional
        Draw the study's progress line on stderr (runs done / total, rate, time left).

    Returns
    -------
    StudyAnalysis
        Figures are closed (not shown); display them from :attr:`StudyAnalysis.figures`.
    """
    out = Path(out)
    t0 = time.perf_counter()
    cfg = montecarlo.StudyConfig(mission.scenario, snr=noise.snr, snr_db=noise.snr_db)
    summary = montecarlo.run_many(cfg, runs, out, progress=progress, force=force)
    study_s = time.perf_counter() - t0
    rows = montecarlo.read_results(out / "results.csv")
    paths = {r["seed"]: np.load(out / "trajectories" / f"seed_{r['seed']:06d}.npy") for r in rows}
    nominal = run_mission(mission)
    noisy = run_mission(mission, seed=noisy_seed, noise=noise)
    a = StudyAnalysis(
        mission=mission,
        noise=noise,
        paper=tuple(paper),
        summary=summary,
        rows=rows,
        paths=paths,
        study_s=study_s,
        nominal=nominal,
        noisy=noisy,
        noisy_seed=noisy_seed,
        noise_stats=noise_statistics(noisy, noise),
        reasons={r: sum(row["reason"] == r for row in rows) for r in OUTCOMES},
    )
    a.tables = {
        "settings": settings_table(mission, noise, runs, out),
        "outcomes": _outcome_table(a),
        "noise": _noise_table(a),
    }
    a.text = _summary_text(a, paper_section)
    a.figures = _figures(a)
    return a


@dataclass(frozen=True)
class PairedOutcomes:
    """Two studies on the same noise seeds, compared seed by seed.

    Attributes
    ----------
    seeds : int
        Seeds both studies ran.
    both : int
        Seeds on which both reached the goal.
    only_a, only_b : int
        Seeds on which only study a (only study b) reached the goal.
    neither : int
        Seeds on which neither did.
    p_value : float
        Two-sided exact McNemar test of equal success rates: the binomial test of ``only_a``
        among the ``only_a + only_b`` discordant seeds at one half (1 when there are none).
    """

    seeds: int
    both: int
    only_a: int
    only_b: int
    neither: int
    p_value: float


def paired_outcomes(rows_a: list[dict], rows_b: list[dict]) -> PairedOutcomes:
    """Compare two studies of the same mission seed by seed (e.g. two settings, two methods).

    Parameters
    ----------
    rows_a, rows_b : list of dict
        ``results.csv`` rows (:func:`~mpcgraph_lib.montecarlo.read_results`): ``seed`` and
        ``success``; only the seeds both studies ran are compared.

    Returns
    -------
    PairedOutcomes

    Raises
    ------
    ConfigError
        The studies share no seed.
    """
    from scipy.stats import binomtest

    a = {int(r["seed"]): bool(r["success"]) for r in rows_a}
    b = {int(r["seed"]): bool(r["success"]) for r in rows_b}
    common = sorted(a.keys() & b.keys())
    if not common:
        raise ConfigError("the two studies share no noise seed")
    pairs = [(a[k], b[k]) for k in common]
    only_a = sum(x and not y for x, y in pairs)
    only_b = sum(y and not x for x, y in pairs)
    discordant = only_a + only_b
    p = float(binomtest(only_a, discordant, 0.5).pvalue) if discordant else 1.0
    return PairedOutcomes(
        seeds=len(common),
        both=sum(x and y for x, y in pairs),
        only_a=only_a,
        only_b=only_b,
        neither=sum(not x and not y for x, y in pairs),
        p_value=p,
    )


def settings_table(mission: Mission, noise: ActuatorNoise, runs: int, out: str | Path) -> str:
    """The settings of a study as a Markdown table.

    Parameters
    ----------
    mission : Mission
        The prepared scenario.
    noise : ActuatorNoise
        The thrust noise of the noisy runs.
    runs : int
        Number of runs.
    out : str or pathlib.Path
        Study folder.

    Returns
    -------
    str
    """
    sc, v, pol = mission.scenario, mission.vessel, mission.policy
    rows = ["| setting | value |", "|---|---|"]
    rows += [
        f"| scenario | {sc.name}: {sc.description} |",
        f"| graph | {mission.graph.n_nodes} nodes (seed {sc.graph_seed}, the same for every run); route of {len(pol.route)} nodes |",
        f"| vessel | {v.name}: {v.n_thrusters} thrusters, MPC bounds F in [{v.bounds.F_min:g}, {v.bounds.F_max:g}] N |",
        f"| NMPC | N = {sc.mpc.horizon}, dt = {sc.mpc.dt:g} s, solver {mission.mpc.solver_name} |",
        f"| noise | SNR = {noise.snr:g} (linear power ratio {noise.snr_linear:g}), saturation +-{noise.saturation:g} N |",
        f"| runs | {runs} (noise seeds 0 .. {runs - 1}); time limit {sc.t_max:g} s per run |",
        f"| study folder | `{out}` |",
    ]
    return "\n".join(rows)


def _outcome_table(a: StudyAnalysis) -> str:
    s, rows, (p_ok, p_runs) = a.summary, a.rows, a.paper
    k, n = s["successes"], s["runs"]
    lo, hi = s["wilson95"]
    p_lo, p_hi = a.wilson_paper
    max_applied = max(row["max_abs_applied_N"] for row in rows)
    tab = [
        "| | ours | paper |",
        "|---|---:|---:|",
        f"| runs | {n} | {p_runs} |",
        f"| reached the goal | {k} | {p_ok} |",
        f"| success rate | {100 * s['rate']:.1f} % | {100 * p_ok / p_runs:.1f} % |",
        f"| 95 % Wilson interval | [{100 * lo:.1f} %, {100 * hi:.1f} %] | [{100 * p_lo:.1f} %, {100 * p_hi:.1f} %] |",
    ]
    tab += [f"| failures: {r} | {a.reasons[r]} | not broken down |" for r in OUTCOMES if r != "goal"]
    tab += [
        f"| failures in total | {n - k} | {p_runs - p_ok} |",
        f"| runs with a recovery (continued from another node) | {s['runs_with_recovery']} ({s['recoveries_total']} recoveries) | not stated |",
        f"| runs with active softened constraints (slack_steps > 0) | {s['runs_with_slack']} | — |",
        f"| runs with failed MPC solves | {sum(row['mpc_failures'] > 0 for row in rows)} | — |",
        f"| steps outside every node (all runs) | {sum(row['outside_steps'] for row in rows)} | — |",
        f"| largest applied force over all runs | {max_applied:.3f} N | saturation {a.noise.saturation:g} N |",
        f"| median MPC solve time (median over runs) | {s['solve_ms_median']:.2f} ms | — |",
    ]
    return "\n".join(tab)


def _noise_table(a: StudyAnalysis) -> str:
    ns, noisy, noise = a.noise_stats, a.noisy, a.noise
    tab = [
        f"| noisy run, seed {a.noisy_seed} | value |",
        "|---|---:|",
        f"| noise power / signal power, before saturation (pooled over the run) | {ns.ratio_pre:.3f} |",
        f"| the same, mean of the per-step ratios | {ns.ratio_pre_mean:.3f} |",
        f"| disturbance power after saturation / signal power | {ns.ratio_post:.3f} |",
        f"| applied force values clipped at +-{noise.saturation:g} N | {100 * ns.clipped:.2f} % |",
        f"| largest commanded force, largest applied force | {np.abs(noisy.F_cmd).max():.3f} N, {np.abs(noisy.F_applied).max():.3f} N |",
        f"| target: 1 / SNR (linear) | {1 / noise.snr_linear:.3f} |",
    ]
    return "\n".join(tab)


def _summary_text(a: StudyAnalysis, paper_section: str) -> str:
    s, (p_ok, p_runs), ns = a.summary, a.paper, a.noise_stats
    k, n, rate = s["successes"], s["runs"], s["rate"]
    lo, hi = s["wilson95"]
    p_lo, p_hi = a.wilson_paper
    inside = p_lo <= rate <= p_hi
    overlap = lo <= p_hi and p_lo <= hi
    max_applied = max(row["max_abs_applied_N"] for row in a.rows)
    where = f"{paper_section}; " if paper_section else ""
    return (
        f"{k} of {n} noisy runs reach the goal: {100 * rate:.1f} % (95 % Wilson interval "
        f"[{100 * lo:.1f} %, {100 * hi:.1f} %]), against the paper's {p_ok} of {p_runs} ({100 * p_ok / p_runs:.1f} %, "
        f"{where}Wilson interval [{100 * p_lo:.1f} %, {100 * p_hi:.1f} %]). Our rate is "
        f"{'inside' if inside else 'outside'} the paper's interval and the two intervals "
        f"{'overlap' if overlap else 'do not overlap'}. Failures by reason: "
        f"{', '.join(f'{r} {c}' for r, c in a.reasons.items() if r != 'goal')}. "
        f"{s['runs_with_recovery']} runs were knocked out of their node and continued from another one "
        f"({s['recoveries_total']} recoveries in all); in {s['runs_with_slack']} runs the softened state "
        f"constraints of the NMPC were active at least once. No applied force exceeded the {a.noise.saturation:g} N "
        f"saturation (largest {max_applied:.2f} N over all runs). In the run shown, the noise before saturation had "
        f"{ns.ratio_pre:.3f} times the power of the commanded forces (target {1 / a.noise.snr_linear:g} for "
        f"SNR = {a.noise.snr:g}, linear), and {ns.ratio_post:.3f} times after saturation, which clipped "
        f"{100 * ns.clipped:.1f} % of the applied values."
    )


def force_window(run: Run, nominal: Run, width: float = 20.0, long_run: int = 800) -> tuple[float, float] | None:
    """The time window Fig. 8(c) / 10(c) magnifies: ``width`` s around Fig. (b)'s largest deviation.

    Parameters
    ----------
    run : simulate.Run
        A noisy run (``t`` in s, ``X[:, :2]`` positions in m, ``steps``).
    nominal : simulate.Run
        The noise-free run of the same mission.
    width : float, optional
        Window length in s.
    long_run : int, optional
        Runs of at most this many steps are readable whole: no window.

    Returns
    -------
    (t0, t1) in s, or None
        The window, inside ``[t_0, t_K]``, centred (where it fits) on the instant at which the
        noisy path is farthest from the noise-free one (:func:`simulate.path_deviation`, the
        point Fig. (b)'s inset magnifies), so (b) and (c) show the same moment.
    """
    if run.steps <= long_run or not len(nominal.X):
        return None
    t = np.asarray(run.t, dtype=float)[: run.steps + 1]
    gap, _ = path_deviation(run.X[: run.steps + 1, :2], nominal.X[:, :2])
    k = int(np.argmax(gap))
    width = min(width, t[-1] - t[0])
    t0 = min(max(t[k] - width / 2, t[0]), t[-1] - width)
    return float(t0), float(t0 + width)


def _figures(a: StudyAnalysis) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    from . import plotting

    k, n = a.summary["successes"], a.summary["runs"]
    title = f"{k} of {n} noisy runs reach the goal (SNR = {a.noise.snr:g}, saturation {a.noise.saturation:g} N)"
    figs = {
        "a": plotting.fig_mc_trajectories(a.mission, a.paths, a.rows, panel="(a)", title=title),
        "b": plotting.fig_noisy_vs_nominal(a.mission, a.noisy, a.nominal, panel="(b)"),
        "c": plotting.fig_forces_cmd_applied(
            a.mission, a.noisy, a.noise.saturation, panel="(c)", window=force_window(a.noisy, a.nominal)
        ),
    }
    for fig in figs.values():
        plt.close(fig)
    return figs


def failures_table(out: str | Path, limit: int = 25, relative_to: str | Path | None = None) -> str:
    """The failed runs of a study folder with their reasons and recordings, as a Markdown table.

    Parameters
    ----------
    out : str or pathlib.Path
        Study folder (``results.csv``; recordings in ``runs/<seed>.rrd``, ``study.rrd``).
    limit : int, optional
        Most failed runs listed (the count of the rest is given).
    relative_to : str or pathlib.Path, optional
        Folder the links are relative to (default: the working directory, a notebook's own).

    Returns
    -------
    str
        A heading line with the study's recording and the command that opens it, then one row
        per failed run: seed, outcome, time in s, recoveries and a link to its ``.rrd`` (or
        "not recorded").
    """
    import os
    import shlex

    from .studyfolder import StudyFolder

    folder = StudyFolder(Path(out), False)
    base = Path(relative_to) if relative_to is not None else Path.cwd()

    def rel(p: Path) -> str:
        return os.path.relpath(p, base)

    rows = montecarlo.read_results(folder.results)
    failed = [r for r in rows if not r["success"]]
    head = f"**{len(failed)} of {len(rows)} runs missed the goal** in `{rel(folder.out)}`"
    if folder.recording.exists():
        head += f"; all runs: [study.rrd]({rel(folder.recording)}) (`mpcgraph view {shlex.quote(rel(folder.out))}`)"
    lines = [head]
    if failed:
        lines += ["", "| seed | outcome | ended at [s] | recoveries | recording |", "|---:|---|---:|---:|---|"]
        for r in failed[:limit]:
            p = folder.run_recording(r["seed"])
            link = f"[runs/{r['seed']}.rrd]({rel(p)})" if p.exists() else "not recorded"
            lines.append(f"| {r['seed']} | {r['reason']} | {r['sim_time_s']:.1f} | {r['recoveries']} | {link} |")
        if len(failed) > limit:
            rest: dict[str, int] = {}
            for r in failed[limit:]:
                rest[r["reason"]] = rest.get(r["reason"], 0) + 1
            lines.append(f"| … | {len(failed) - limit} more: {rest} | | | `runs/` |")
    return "\n".join(lines) + "\n"


def recordings_overview(
    studies: dict[str, str | Path], per_study: int = 3, relative_to: str | Path | None = None
) -> str:
    """Several studies' recordings at a glance, as a Markdown table (one row per study).

    Parameters
    ----------
    studies : dict
        Label -> study folder.
    per_study : int, optional
        Failed runs linked per study (the first by seed; :func:`failures_table` lists them all).
    relative_to : str or pathlib.Path, optional
        Folder the links are relative to (default: the working directory, a notebook's own).

    Returns
    -------
    str
        Columns: study, runs, runs that missed the goal, link to ``study.rrd``, links to the first
        failed runs' ``runs/<seed>.rrd``.
    """
    import os

    from .studyfolder import StudyFolder

    base = Path(relative_to) if relative_to is not None else Path.cwd()
    lines = ["| study | runs | missed the goal | all runs | first failed runs |", "|---|---:|---:|---|---|"]
    for label, out in studies.items():
        folder = StudyFolder(Path(out), False)
        rows = montecarlo.read_results(folder.results)
        failed = [r for r in rows if not r["success"]]
        rec = folder.recording
        whole = f"[study.rrd]({os.path.relpath(rec, base)})" if rec.exists() else "not recorded"
        links = [
            f"[{r['seed']}]({os.path.relpath(folder.run_recording(r['seed']), base)}) {r['reason']}"
            if folder.run_recording(r["seed"]).exists()
            else f"{r['seed']} {r['reason']} (not recorded)"
            for r in failed[:per_study]
        ]
        more = f", … {len(failed) - per_study} more" if len(failed) > per_study else ""
        lines.append(f"| {label} | {len(rows)} | {len(failed)} | {whole} | {', '.join(links)}{more} |")
    return "\n".join(lines) + "\n"
