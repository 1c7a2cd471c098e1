"""Statistics of a user study (paper IV): the numbers behind Table I, Table II and Fig. 10.

The input is plain data read from a study database (:class:`StudyData`: the kept trials, the
questionnaire answers); the output is plain frozen dataclasses that the report renders. Every
test comes from scipy or statsmodels; what this module adds is the choice of test and the reason
for it, which every :class:`StatResult` carries:

* descriptive statistics per task, item and condition (:class:`Summary`): mean, sd, median and
  range over the kept trials, and a 95 % confidence interval (Student's t, ``scipy.stats.t``) of
  the mean over participants, each participant's mean weighing once (trials of one person are
  not independent samples of people, so one participant gives no interval);
* one-way ANOVA across the patterns, as the paper ran it on the kept trials (statsmodels ``ols``
  and ``anova_lm``, with eta squared), for the tracing mean error and, for targeting, the
  formation error and each drone's error; Kruskal-Wallis when the residuals fail Shapiro-Wilk;
* repeated-measures ANOVA over the conditions within participants (statsmodels ``AnovaRM``, with
  partial eta squared) when every participant has every cell; Wilcoxon signed-rank (2 levels) or
  Friedman (3+ levels) when the residuals fail Shapiro-Wilk, or for ordinal Likert answers;
* chi-square goodness of fit on the preference counts (``scipy.stats.chisquare``) and, as paper
  IV.B did, chi-square independence between the answers to two questionnaire items
  (``scipy.stats.chi2_contingency``, with Cramér's V);
* raw NASA-TLX (the mean of the six subscales) and, with the 15 pairwise comparisons, the weighted
  TLX (weights = times each subscale was chosen; sum of rating times weight over 15).

A test that cannot run says so in ``missing`` (e.g. "needs ≥ 2 participants") instead of failing.
"""

from __future__ import annotations

import itertools
import warnings
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import pandas as pd
import scipy.stats
from scipy.stats.contingency import association
from statsmodels.formula.api import ols
from statsmodels.stats.anova import AnovaRM, anova_lm

from swarmpaint.study.questionnaires import PAIR_SEPARATOR, TLX_PAIR_LIST
from swarmpaint.study.questionnaires import TLX_SUBSCALES as TLX_SUBSCALES
from swarmpaint.study.studyfile import Condition as Condition

Array = npt.NDArray[np.float64]

CONFIDENCE = 0.95
"""Level of every confidence interval."""
ALPHA = 0.05
"""Significance level, also of the Shapiro-Wilk normality check that picks the test."""
TLX_PAIRS = tuple(f"{a}{PAIR_SEPARATOR}{b}" for a, b in TLX_PAIR_LIST)
"""The 15 pairwise comparisons of the weighted TLX, as stored in the answer table."""
TRACING_METRICS = ("max_error_m", "mean_error_m", "rmse_m", "time_s")
TARGETING_METRICS = ("mean_error_m", "max_error_m", "centroid_error_m", "time_s")
ALL_ITEMS = "*"
"""The item of a summary over every item of a task."""
NEEDS_PARTICIPANTS = "needs ≥ 2 participants"


@dataclass(frozen=True)
class TrialRecord:
    """One scored trial (a row of the trial table, with its per-drone errors for targeting)."""

    id: int
    participant: str
    condition: str
    input: str
    control_mode: str
    shape_assist: str
    task: str
    item: str
    repetition: int
    time_s: float
    max_error_m: float | None
    mean_error_m: float | None
    rmse_m: float | None
    centroid_error_m: float | None
    completed: bool
    kept: bool
    drone_errors_m: tuple[tuple[int, float], ...] = ()

    def metric(self, name: str) -> float | None:
        """The value of ``name`` (a trial column or ``drone_K_error_m``), None where not stored."""
        if name.startswith("drone_") and name.endswith("_error_m"):
            drone = int(name[len("drone_") : -len("_error_m")])
            return dict(self.drone_errors_m).get(drone)
        value = getattr(self, name)
        return None if value is None else float(value)


@dataclass(frozen=True)
class AnswerRecord:
    """One questionnaire answer (a row of the answer table)."""

    participant: str
    condition: str
    questionnaire: str
    item: str
    value: float | None
    text: str | None


@dataclass(frozen=True)
class StudyData:
    """What the statistics need from a study database: kept trials, answers, streams."""

    name: str
    scale: str
    """Questionnaire scale: "likert7" (1..7, the paper's) or "nasa" (0..100)."""
    conditions: tuple[Condition, ...]
    participants: tuple[str, ...]
    trials: tuple[TrialRecord, ...]
    """Kept trials only (trial.kept = 1)."""
    answers: tuple[AnswerRecord, ...]
    n_trials_stored: int = 0
    """Every trial in the database, kept or not."""
    streams: Mapping[tuple[int, str], Array] = field(default_factory=dict)
    """(trial id, kind) -> points (n, 4): t_s, x_m, y_m, z_m, for the kept trials."""
    item_order: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """task -> its items in the study file's order (items not named there come after)."""
    simulated: tuple[str, ...] = ()
    """The participants that are simulated."""

    def active_participants(self) -> list[str]:
        """The participants with a kept trial or an answer (others are only registered)."""
        active = {t.participant for t in self.trials} | {a.participant for a in self.answers}
        return [p for p in self.participants if p in active] + sorted(
            active - set(self.participants)
        )

    def condition(self, condition_id: str) -> Condition:
        """The condition with this id (a plain one if the study file did not name it)."""
        for cond in self.conditions:
            if cond.id == condition_id:
                return cond
        return Condition(condition_id, "hand", "drawing")

    def tasks(self) -> list[str]:
        """The tasks with kept trials, tracing first."""
        present = {t.task for t in self.trials}
        return [t for t in ("tracing", "targeting") if t in present]

    def items(self, task: str) -> list[str]:
        """The items of ``task``: the study file's order, then others as they first appear."""
        present = list(dict.fromkeys(t.item for t in self.trials if t.task == task))
        named = [i for i in self.item_order.get(task, ()) if i in present]
        return named + [i for i in present if i not in named]

    def task_conditions(self, task: str) -> list[str]:
        """The conditions of ``task``, in the study file's order."""
        present = {t.condition for t in self.trials if t.task == task}
        ordered = [c.id for c in self.conditions if c.id in present]
        return ordered + sorted(present - set(ordered))

    def drones(self) -> list[int]:
        """The drone indices of the targeting trials."""
        return sorted({d for t in self.trials for d, _ in t.drone_errors_m})


@dataclass(frozen=True)
class Summary:
    """Descriptive statistics of one cell; the CI is of the mean over participants' means."""

    n_trials: int
    n_participants: int
    mean: float
    sd: float | None
    median: float
    minimum: float
    maximum: float
    ci_low: float | None
    ci_high: float | None
    missing: str = ""
    """What could not be computed and why ("" when everything was)."""


@dataclass(frozen=True)
class CellSummary:
    """The summary of one metric for one (task, item, condition); item ``*`` = all items."""

    task: str
    item: str
    condition: str
    metric: str
    summary: Summary


@dataclass(frozen=True)
class StatResult:
    """One hypothesis test: which ran, why, and its numbers; ``missing`` when it could not run."""

    name: str
    """What was compared, e.g. "tracing mean_error_m by item (hand-drawing)"."""
    test: str
    """"one-way ANOVA", "Kruskal-Wallis H", "repeated-measures ANOVA", ..., or "" if none ran."""
    why: str
    statistic_name: str = ""
    statistic: float | None = None
    df: tuple[float, ...] = ()
    p: float | None = None
    effect_name: str = ""
    effect: float | None = None
    n: int = 0
    """Observations (trials, participants or answers) the test used."""
    normality_p: float | None = None
    """Shapiro-Wilk p of the residuals, when checked."""
    missing: str = ""
    family: str = ""
    """"between" (one-way across items), "within" (across conditions), "preference" or
    "independence" (of two questionnaire items)."""


@dataclass(frozen=True)
class TlxSummary:
    """Raw and weighted NASA-TLX of one condition over participants."""

    condition: str
    raw: Summary | None
    weighted: Summary | None
    missing: str = ""


@dataclass(frozen=True)
class ItemSummary:
    """The answers to one questionnaire item in one condition."""

    questionnaire: str
    item: str
    condition: str
    summary: Summary


@dataclass(frozen=True)
class Analysis:
    """Everything :func:`analyze` computed from a study."""

    cells: tuple[CellSummary, ...]
    tests: tuple[StatResult, ...]
    tlx: tuple[TlxSummary, ...]
    answers: tuple[ItemSummary, ...]
    preference_counts: Mapping[str, int]
    notes: tuple[str, ...]
    """Study-level remarks: what could not be computed at all and why."""

    def cell(self, task: str, item: str, condition: str, metric: str) -> Summary | None:
        """The summary of one cell, None when the study has no such trials."""
        for c in self.cells:
            if (c.task, c.item, c.condition, c.metric) == (task, item, condition, metric):
                return c.summary
        return None


def mean_ci(values: Sequence[float]) -> tuple[float, float] | None:
    """The 95 % t confidence interval of the mean of ``values``; None for fewer than 2."""
    x = np.asarray(values, dtype=np.float64)
    if x.size < 2:
        return None
    mean = float(np.mean(x))
    sem = float(scipy.stats.sem(x))
    if sem == 0.0:
        return mean, mean
    low, high = scipy.stats.t.interval(CONFIDENCE, x.size - 1, loc=mean, scale=sem)
    return float(low), float(high)


def summarize(values: Sequence[float], participants: Sequence[str]) -> Summary:
    """Mean, sd, median and range of ``values``; the CI over the per-participant means.

    ``participants[i]`` is whose value ``values[i]`` is; ``values`` must not be empty.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0 or x.size != len(participants):
        raise ValueError("summarize needs one participant per value and at least one value")
    per_person: dict[str, list[float]] = defaultdict(list)
    for value, person in zip(x, participants, strict=True):
        per_person[person].append(float(value))
    ci = mean_ci([float(np.mean(v)) for v in per_person.values()])
    missing = [] if ci is not None else [f"no 95 % CI: {NEEDS_PARTICIPANTS}"]
    if x.size < 2:
        missing.append("no sd: needs ≥ 2 trials")
    return Summary(
        n_trials=int(x.size),
        n_participants=len(per_person),
        mean=float(np.mean(x)),
        sd=float(np.std(x, ddof=1)) if x.size >= 2 else None,
        median=float(np.median(x)),
        minimum=float(np.min(x)),
        maximum=float(np.max(x)),
        ci_low=None if ci is None else ci[0],
        ci_high=None if ci is None else ci[1],
        missing="; ".join(missing),
    )


def shapiro_p(values: Sequence[float], what: str = "residuals") -> tuple[float | None, str]:
    """Shapiro-Wilk p of ``values`` (the ``what`` of a model), or None and why not checked."""
    r = np.asarray(values, dtype=np.float64)
    if r.size < 3:
        return None, f"normality not checked (Shapiro-Wilk needs ≥ 3 {what})"
    if float(np.ptp(r)) <= 1e-12 * max(1.0, float(np.max(np.abs(r)))):
        return None, f"normality not checked (the {what} are all equal)"
    return float(scipy.stats.shapiro(r).pvalue), ""


def _choose(normality_p: float | None, note: str, what: str = "residuals") -> tuple[bool, str]:
    """Whether to run the parametric test, and the reason given in the report."""
    if normality_p is None:
        return True, note
    if normality_p < ALPHA:
        return False, f"the {what} fail Shapiro-Wilk (p = {normality_p:.3g} < {ALPHA})"
    return True, f"the {what} pass Shapiro-Wilk (p = {normality_p:.3g} ≥ {ALPHA})"


def _one_way(groups: Mapping[str, Sequence[float]], n_participants: int, name: str) -> StatResult:
    """:func:`one_way`, before its family is set."""
    groups = {g: list(v) for g, v in groups.items() if len(v) > 0}
    n = sum(len(v) for v in groups.values())
    why = "between-group comparison, as the paper's one-way ANOVA"
    if len(groups) < 2:
        return StatResult(name, "", why, n=n, missing="needs ≥ 2 groups with trials")
    if n_participants < 2:
        return StatResult(name, "", why, n=n, missing=NEEDS_PARTICIPANTS)
    if n <= len(groups):
        return StatResult(name, "", why, n=n, missing="needs more trials than groups")
    residuals = [x - float(np.mean(v)) for v in groups.values() for x in v]
    if float(np.ptp(residuals)) == 0.0:
        return StatResult(name, "", why, n=n, missing="no variation within the groups")
    normality, note = shapiro_p(residuals)
    parametric, reason = _choose(normality, note)
    if parametric:
        frame = pd.DataFrame(
            {
                "value": [x for v in groups.values() for x in v],
                "group": [g for g, v in groups.items() for _ in v],
            }
        )
        table = anova_lm(ols("value ~ C(group)", data=frame).fit(), typ=2)
        ss_group, ss_resid = float(table["sum_sq"].iloc[0]), float(table["sum_sq"].iloc[1])
        return StatResult(
            name, "one-way ANOVA", reason, statistic_name="F",
            statistic=float(table["F"].iloc[0]),
            df=(float(table["df"].iloc[0]), float(table["df"].iloc[1])),
            p=float(table["PR(>F)"].iloc[0]), effect_name="η²",
            effect=ss_group / (ss_group + ss_resid), n=n, normality_p=normality,
        )  # fmt: skip
    h, p = scipy.stats.kruskal(*groups.values())
    return StatResult(
        name, "Kruskal-Wallis H", reason, statistic_name="H", statistic=float(h),
        df=(float(len(groups) - 1),), p=float(p), effect_name="ε²", effect=float(h) / (n - 1),
        n=n, normality_p=normality,
    )  # fmt: skip


def _within(
    values: Mapping[str, Mapping[str, float]],
    levels: Sequence[str],
    name: str,
    *,
    ordinal: bool = False,
) -> StatResult:
    """:func:`within`, before its family is set."""
    why = "within-participant comparison of the conditions"
    if len(levels) < 2:
        return StatResult(name, "", why, missing="needs ≥ 2 conditions")
    lacking = sorted(p for p, row in values.items() if any(lvl not in row for lvl in levels))
    if lacking:
        return StatResult(
            name,
            "",
            why,
            n=len(values),
            missing=f"participants {', '.join(lacking)} lack a condition (needs every cell)",
        )
    if len(values) < 2:
        return StatResult(name, "", why, n=len(values), missing=NEEDS_PARTICIPANTS)
    frame = pd.DataFrame(
        [(p, lvl, float(row[lvl])) for p, row in values.items() for lvl in levels],
        columns=["subject", "level", "value"],
    )
    if ordinal:
        return _within_rank(frame, levels, name, "ordinal (Likert) answers", None)
    if float(np.ptp(frame["value"])) == 0.0:
        return StatResult(name, "", why, n=len(values), missing="every value is the same")
    residuals = ols("value ~ C(level) + C(subject)", data=frame).fit().resid.to_numpy(float)
    if float(np.ptp(residuals)) <= 1e-12 * max(1.0, float(np.ptp(frame["value"]))):
        reason = "no residual variance (every participant differs by the same amount): F undefined"
        return _within_rank(frame, levels, name, reason, None)
    checked, what = list(residuals), "residuals"
    if len(levels) == 2:  # the residuals are ± half the paired differences: test those
        wide = frame.pivot(index="subject", columns="level", values="value")
        checked, what = list(wide[levels[0]] - wide[levels[1]]), "paired differences"
    normality, note = shapiro_p(checked, what)
    parametric, reason = _choose(normality, note, what)
    if not parametric:
        return _within_rank(frame, levels, name, reason, normality)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        row = AnovaRM(frame, "value", "subject", within=["level"]).fit().anova_table.iloc[0]
    f, df1, df2 = float(row["F Value"]), float(row["Num DF"]), float(row["Den DF"])
    return StatResult(
        name, "repeated-measures ANOVA", reason, statistic_name="F", statistic=f, df=(df1, df2),
        p=float(row["Pr > F"]), effect_name="partial η²", effect=f * df1 / (f * df1 + df2),
        n=len(values), normality_p=normality,
    )  # fmt: skip


def _within_rank(
    frame: pd.DataFrame, levels: Sequence[str], name: str, reason: str, normality: float | None
) -> StatResult:
    """Wilcoxon signed-rank (2 levels, rank-biserial r) or Friedman (3+, Kendall's W)."""
    wide = frame.pivot(index="subject", columns="level", values="value")[list(levels)]
    n = int(wide.shape[0])
    if len(levels) == 2:
        a, b = wide.iloc[:, 0].to_numpy(float), wide.iloc[:, 1].to_numpy(float)
        diff = a - b
        if np.all(diff == 0.0):
            return StatResult(name, "", reason, n=n, missing="every paired difference is zero")
        res = scipy.stats.wilcoxon(a, b)
        nonzero = diff[diff != 0.0]
        ranks = scipy.stats.rankdata(np.abs(nonzero))
        r = float((ranks[nonzero > 0].sum() - ranks[nonzero < 0].sum()) / ranks.sum())
        return StatResult(
            name, "Wilcoxon signed-rank", reason, statistic_name="W",
            statistic=float(res.statistic), df=(), p=float(res.pvalue),
            effect_name="rank-biserial r", effect=r, n=n, normality_p=normality,
        )  # fmt: skip
    columns = [wide[lvl].to_numpy(float) for lvl in levels]
    if all(np.array_equal(columns[0], c) for c in columns[1:]):
        return StatResult(name, "", reason, n=n, missing="every participant gave the same values")
    chi2, p = scipy.stats.friedmanchisquare(*columns)
    return StatResult(
        name, "Friedman", reason, statistic_name="χ²", statistic=float(chi2),
        df=(float(len(levels) - 1),), p=float(p), effect_name="Kendall's W",
        effect=float(chi2) / (n * (len(levels) - 1)), n=n, normality_p=normality,
    )  # fmt: skip


def _preference_test(choices: Sequence[str], options: Sequence[str]) -> StatResult:
    """:func:`preference_test`, before its family is set."""
    name = "preferred condition"
    why = "counts of one categorical answer against an even split"
    counts = Counter(choices)
    observed = [counts.get(o, 0) for o in options]
    n = len(choices)
    if len(options) < 2:
        return StatResult(name, "", why, n=n, missing="needs ≥ 2 conditions to prefer")
    if n < 2:
        return StatResult(name, "", why, n=n, missing=NEEDS_PARTICIPANTS)
    chi2, p = scipy.stats.chisquare(observed)
    if n / len(options) < 5:
        why += f"; expected count {n / len(options):.3g} < 5 per condition, read p with care"
    return StatResult(
        name, "chi-square goodness of fit", why, statistic_name="χ²", statistic=float(chi2),
        df=(float(len(options) - 1),), p=float(p), effect_name="Cohen's w",
        effect=float(np.sqrt(chi2 / n)), n=n,
    )  # fmt: skip


def _independence_test(
    first: Mapping[str, float], second: Mapping[str, float], name: str
) -> StatResult:
    """:func:`independence_test`, before its family is set."""
    why = "answer frequencies of two items cross-tabulated over participants (paper IV.B)"
    people = sorted(set(first) & set(second))
    if len(people) < 2:
        return StatResult(name, "", why, n=len(people), missing=NEEDS_PARTICIPANTS)
    table = pd.crosstab(
        pd.Series([first[p] for p in people], name="a"),
        pd.Series([second[p] for p in people], name="b"),
    ).to_numpy()
    if min(table.shape) < 2:
        return StatResult(
            name, "", why, n=len(people), missing="one of the items has a single answer value"
        )
    res = scipy.stats.chi2_contingency(table)
    return StatResult(
        name, "chi-square independence", why, statistic_name="χ²", statistic=float(res.statistic),
        df=(float(res.dof),), p=float(res.pvalue), effect_name="Cramér's V",
        effect=float(association(table, method="cramer")), n=len(people),
    )  # fmt: skip


def one_way(groups: Mapping[str, Sequence[float]], n_participants: int, name: str) -> StatResult:
    """One-way ANOVA of the values across ``groups`` (Kruskal-Wallis if the residuals are not
    normal); ``n_participants``: the people behind the values, one person gives no test."""
    return replace(_one_way(groups, n_participants, name), family="between")


def within(
    values: Mapping[str, Mapping[str, float]],
    levels: Sequence[str],
    name: str,
    *,
    ordinal: bool = False,
) -> StatResult:
    """Compare ``levels`` within participants: ``values[participant][level]`` -> one number.

    Repeated-measures ANOVA (statsmodels ``AnovaRM``) when the residuals pass Shapiro-Wilk,
    else (or for ``ordinal`` answers) Wilcoxon signed-rank for 2 levels, Friedman for more.
    Every participant must have every level.
    """
    return replace(_within(values, levels, name, ordinal=ordinal), family="within")


def preference_test(choices: Sequence[str], options: Sequence[str]) -> StatResult:
    """Chi-square goodness of fit of the preference counts against an even split over ``options``."""
    return replace(_preference_test(choices, options), family="preference")


def independence_test(
    first: Mapping[str, float], second: Mapping[str, float], name: str
) -> StatResult:
    """Chi-square independence of two items' answers (participant -> value), as paper IV.B."""
    return replace(_independence_test(first, second, name), family="independence")


def raw_tlx(ratings: Mapping[str, float]) -> float:
    """Raw (unweighted) NASA-TLX: the mean of the six subscale ratings."""
    return float(np.mean([ratings[s] for s in TLX_SUBSCALES]))


def tlx_weights(choices: Mapping[str, str]) -> dict[str, int]:
    """Weights of the weighted TLX: how often each subscale was chosen in the 15 pairs."""
    counts = Counter(choices[pair] for pair in TLX_PAIRS)
    return {s: counts.get(s, 0) for s in TLX_SUBSCALES}


def weighted_tlx(ratings: Mapping[str, float], weights: Mapping[str, float]) -> float:
    """Weighted NASA-TLX: sum of rating times weight over the sum of weights (15 for the pairs)."""
    total = float(sum(weights[s] for s in TLX_SUBSCALES))
    return float(sum(ratings[s] * weights[s] for s in TLX_SUBSCALES)) / total


def analyze(study: StudyData) -> Analysis:
    """Every summary and test of the study; see the module docstring for what runs when."""
    notes: list[str] = []
    active = study.active_participants()
    if len(active) < 2:
        notes.append(
            f"{'one participant (' + active[0] + ')' if active else 'no participant'} with data: "
            f"no confidence intervals and no tests ({NEEDS_PARTICIPANTS})"
        )
    if not study.trials:
        notes.append("no kept trials: no tables")
    cells = [c for task in study.tasks() for c in _cells(study, task)]
    tests = [r for task in study.tasks() for r in _task_tests(study, task)]
    tlx, answers, q_tests, counts, q_notes = _questionnaires(study)
    return Analysis(
        tuple(cells),
        tuple(tests + q_tests),
        tuple(tlx),
        tuple(answers),
        counts,
        tuple(notes + q_notes),
    )


def _metrics(study: StudyData, task: str) -> list[str]:
    if task == "tracing":
        return list(TRACING_METRICS)
    return list(TARGETING_METRICS) + [f"drone_{d}_error_m" for d in study.drones()]


def _cells(study: StudyData, task: str) -> Iterable[CellSummary]:
    for condition in study.task_conditions(task):
        for item in [*study.items(task), ALL_ITEMS]:
            trials = [
                t
                for t in study.trials
                if t.task == task and t.condition == condition and item in (t.item, ALL_ITEMS)
            ]
            for metric in _metrics(study, task):
                pairs = [(v, t.participant) for t in trials if (v := t.metric(metric)) is not None]
                if pairs:
                    values, people = zip(*pairs, strict=True)
                    yield CellSummary(task, item, condition, metric, summarize(values, people))


def _values(trials: Iterable[TrialRecord], metric: str) -> list[float]:
    return [v for t in trials if (v := t.metric(metric)) is not None]


def metric_label(task: str, metric: str) -> str:
    """A metric's name in words: "mean error", "formation mean error", "drone 2 error", "time"."""
    if metric.startswith("drone_"):
        return f"drone {int(metric.split('_')[1]) + 1} error"
    if task == "targeting" and metric in ("mean_error_m", "max_error_m"):
        return "formation mean error" if metric == "mean_error_m" else "largest drone error"
    return metric.removesuffix("_m").removesuffix("_s").replace("_", " ")


def _task_tests(study: StudyData, task: str) -> list[StatResult]:
    """One-way ANOVAs across items per condition; comparisons of the conditions if 2+."""
    trials = [t for t in study.trials if t.task == task]
    results = [r for c in study.task_conditions(task) for r in _between_tests(study, task, c)]
    if len(study.task_conditions(task)) >= 2:
        for metric in ("mean_error_m", "time_s"):
            for item in [*study.items(task), ALL_ITEMS]:
                results.append(_condition_test(study, trials, task, metric, item))
    return results


def _between_tests(study: StudyData, task: str, condition: str) -> list[StatResult]:
    """As the paper: the error across the items (patterns); for targeting also per drone,
    and the drones' errors against each other per pattern."""
    mine = [t for t in study.trials if t.task == task and t.condition == condition]
    people = len({t.participant for t in mine})
    items = study.items(task)
    metrics = ["mean_error_m"]
    if task == "targeting":
        metrics += [f"drone_{d}_error_m" for d in study.drones()]
    results = []
    for metric in metrics:
        groups = {i: _values((t for t in mine if t.item == i), metric) for i in items}
        name = f"{task} {metric_label(task, metric)} by item ({condition})"
        results.append(one_way(groups, people, name))
    if task == "targeting":
        for item in items:
            of_item = [t for t in mine if t.item == item]
            by_drone = {
                f"drone {d + 1}": _values(of_item, f"drone_{d}_error_m") for d in study.drones()
            }
            name = f"targeting drone error by drone ({item}, {condition})"
            results.append(one_way(by_drone, people, name))
    return results


def _condition_test(
    study: StudyData, trials: Sequence[TrialRecord], task: str, metric: str, item: str
) -> StatResult:
    """The conditions compared within participants on each one's mean of ``metric``."""
    cell: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for t in trials:
        value = t.metric(metric)
        if item in (t.item, ALL_ITEMS) and value is not None:
            cell[t.participant][t.condition].append(value)
    means = {p: {c: float(np.mean(v)) for c, v in row.items()} for p, row in cell.items()}
    label = "all items" if item == ALL_ITEMS else item
    name = f"{task} {metric_label(task, metric)} by condition ({label})"
    return within(means, study.task_conditions(task), name)


def _questionnaires(
    study: StudyData,
) -> tuple[list[TlxSummary], list[ItemSummary], list[StatResult], dict[str, int], list[str]]:
    """TLX, per-item answer summaries, their tests and the preference counts."""
    by_item = _rated_answers(study)
    conditions = [c.id for c in study.conditions]
    conditions += sorted({c for per in by_item.values() for c in per} - set(conditions))
    conditions = [c for c in conditions if any(c in per for per in by_item.values())]
    answers = [
        ItemSummary(q, item, c, summarize(list(per[c].values()), list(per[c])))
        for (q, item), per in by_item.items()
        for c in conditions
        if per.get(c)
    ]
    groups = _comparison_groups(study, conditions)
    notes = [] if groups or not conditions else ["questionnaires: one condition, no comparison"]
    tests = [
        within(_by_person(per, group), group, f"{q} {item} by condition ({label})", ordinal=True)
        for (q, item), per in by_item.items()
        for label, group in groups
    ]
    tlx, scores, tlx_notes = _tlx(study, conditions, by_item)
    notes += tlx_notes
    for kind, per_person in scores.items():
        for label, group in groups:
            tests.append(
                within(_restrict(per_person, group), group, f"{kind} by condition ({label})")
            )
    for c in conditions:
        keys = [k for k in by_item if c in by_item[k]]
        for ka, kb in itertools.combinations(keys, 2):
            name = f"{ka[1]} vs {kb[1]} ({c})"
            tests.append(independence_test(by_item[ka][c], by_item[kb][c], name))
    choices = [a.text for a in study.answers if a.questionnaire == "preference" and a.text]
    counts: dict[str, int] = {}
    if choices:
        options = list(dict.fromkeys([c.id for c in study.conditions] + choices))
        counts = {o: choices.count(o) for o in options}
        tests.append(preference_test(choices, options))
    return tlx, answers, tests, counts, notes


def _rated_answers(study: StudyData) -> dict[tuple[str, str], dict[str, dict[str, float]]]:
    """(questionnaire, item) -> condition -> participant -> rating, for TLX and Likert items."""
    by_item: dict[tuple[str, str], dict[str, dict[str, float]]] = defaultdict(dict)
    for a in study.answers:
        if a.questionnaire in ("tlx", "likert") and a.value is not None:
            per_condition = by_item[(a.questionnaire, a.item)].setdefault(a.condition, {})
            per_condition[a.participant] = float(a.value)
    order = {("tlx", s): k for k, s in enumerate(TLX_SUBSCALES)}
    keys = sorted(by_item, key=lambda key: order.get(key, len(order)))  # TLX first, then Likert
    return {key: by_item[key] for key in keys}


def _comparison_groups(study: StudyData, conditions: Sequence[str]) -> list[tuple[str, list[str]]]:
    """The sets of conditions whose answers are compared: those of each task with 2+ of them."""
    groups = []
    for task in study.tasks():
        group = [c for c in study.task_conditions(task) if c in conditions]
        if len(group) >= 2:
            groups.append((task, group))
    if not groups and len(conditions) >= 2:
        groups.append(("all conditions", list(conditions)))
    return groups


def _by_person(
    per: Mapping[str, Mapping[str, float]], conditions: Sequence[str]
) -> dict[str, dict[str, float]]:
    """condition -> participant -> value  to  participant -> condition -> value (``conditions``)."""
    out: dict[str, dict[str, float]] = defaultdict(dict)
    for condition in conditions:
        for person, value in per.get(condition, {}).items():
            out[person][condition] = value
    return dict(out)


def _restrict(
    per_person: Mapping[str, Mapping[str, float]], conditions: Sequence[str]
) -> dict[str, dict[str, float]]:
    """Only the ``conditions`` of each participant, and only participants with any of them."""
    out = {p: {c: v for c, v in row.items() if c in conditions} for p, row in per_person.items()}
    return {p: row for p, row in out.items() if row}


def _tlx(
    study: StudyData,
    conditions: Sequence[str],
    by_item: Mapping[tuple[str, str], Mapping[str, Mapping[str, float]]],
) -> tuple[list[TlxSummary], dict[str, dict[str, dict[str, float]]], list[str]]:
    """Raw and weighted TLX summaries per condition, the scores (kind -> participant ->
    condition -> score) and notes on incomplete pairwise comparisons."""
    weights, notes = _pair_weights(study)
    scores: dict[str, dict[str, dict[str, float]]] = {"raw TLX": {}, "weighted TLX": {}}
    summaries = []
    for c in conditions:
        rated = [set(by_item.get(("tlx", s), {}).get(c, {})) for s in TLX_SUBSCALES]
        people = sorted(set.intersection(*rated))
        for p in people:
            ratings = {s: by_item[("tlx", s)][c][p] for s in TLX_SUBSCALES}
            scores["raw TLX"].setdefault(p, {})[c] = raw_tlx(ratings)
            if p in weights:
                scores["weighted TLX"].setdefault(p, {})[c] = weighted_tlx(ratings, weights[p])
        if not people:
            if any(rated):
                summaries.append(
                    TlxSummary(c, None, None, "no participant rated all six subscales")
                )
            continue
        raw = [scores["raw TLX"][p][c] for p in people]
        weighted_people = [p for p in people if p in weights]
        weighted = [scores["weighted TLX"][p][c] for p in weighted_people]
        summaries.append(
            TlxSummary(
                c,
                summarize(raw, people),
                summarize(weighted, weighted_people) if weighted else None,
                ""
                if weighted
                else "no weighted TLX: no complete set of the 15 pairwise comparisons",
            )
        )
    return summaries, {k: v for k, v in scores.items() if v}, notes


def _pair_weights(study: StudyData) -> tuple[dict[str, dict[str, int]], list[str]]:
    """Each participant's TLX weights from a complete set of the 15 pairwise comparisons."""
    pairs: dict[str, dict[str, str]] = defaultdict(dict)
    for a in study.answers:
        if a.questionnaire == "tlx_pairs" and a.text:
            pairs[a.participant][a.item] = a.text
    weights = {p: tlx_weights(ch) for p, ch in pairs.items() if all(k in ch for k in TLX_PAIRS)}
    notes = [
        f"no weighted TLX for {p}: {sum(k in ch for k in TLX_PAIRS)} of the 15 pairwise "
        "comparisons answered"
        for p, ch in sorted(pairs.items())
        if p not in weights
    ]
    return weights, notes
