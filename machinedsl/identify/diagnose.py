"""What the model misses: score candidate effects against the residuals of the current fit.

After the fit, the residual r is orthogonal to the instrument offsets and to the fitted model's
columns. For each candidate (a statement from :mod:`machinedsl.identify.candidates`: the library, and
the strongest period of the residuals' periodogram) its design columns C are projected onto the same
complement (C⊥) — in coefficient space, see :mod:`machinedsl.identify.screening`. Then:

- **alias detection**: a candidate whose C⊥ vanishes (relative to C) cannot be told apart from the
  model and the offsets, or is invisible at the measured points (a cyclic error sampled once per
  period) — it is listed under ``aliased``, not scored as absent;
- **score (Lagrange-multiplier) test**: LM = dof · ‖P_C⊥ r‖² / ‖r‖² ~ χ²(rank C⊥) under "no effect";
- **stopping rule**: a candidate is *significant* when its Bonferroni-corrected p-value (over all candidates,
  a periodogram's counting as every frequency it searched) is below
  ``ALPHA``, its ΔBIC below ``BIC_GATE``, and the effect it explains is at least ``PRACTICAL`` × the
  noise (RMS), so that tiny real-but-irrelevant effects do not count;
- **forward selection**: the best significant candidate (lowest ΔBIC) is added, the others are
  re-scored against the new residual (those it explains become its ``aliases``), until none passes.

The noise (µm) is estimated from repeated points when the data have enough of them, else from the
final model's residual degrees of freedom.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp
from scipy import stats

from machinedsl.errors import MachineDSLError
from machinedsl.identify.candidates import Candidate, library
from machinedsl.identify.candidates_sensors import sensor_terms
from machinedsl.identify.continuous import estimated_candidates, family_terms
from machinedsl.identify.file_noise import FileNoise, file_noise
from machinedsl.identify.fit import FitResult, finite, fit_problem
from machinedsl.identify.groups import SAME_EFFECT, choose, mutual
from machinedsl.identify.heldout import K_FOLDS, HeldOut
from machinedsl.identify.heldout import folds as fold_ids
from machinedsl.identify.problem import Problem
from machinedsl.identify.screening import CandidateColumns, ModelSpan, Screen, candidate_expressions
from machinedsl.identify.sensor_findings import SensorFinding, sensor_findings
from machinedsl.identify.sensor_lags import sensor_estimates
from machinedsl.kinematics.evaluate import FirstOrderModel
from machinedsl.kinematics.points import PointModels
from machinedsl.language import extend
from machinedsl.language.edit import errors_block, term_statement
from machinedsl.measure import Measurements
from machinedsl.model import Machine
from machinedsl.terms import kind_rank
from machinedsl.terms.base import DIRECTION, TIME
from machinedsl.terms.call import ModelCall

ALPHA = 0.01
BIC_GATE = -10.0
PRACTICAL = 0.1
MAX_STEPS = 6


@dataclass(frozen=True)
class Scored:
    """One candidate's test result (µm; ``dof``: columns it adds that the data can see)."""

    candidate: Candidate
    dof: int
    rms_after: float
    p_value: float
    delta_bic: float
    effect_rms: float
    significant: bool = False
    aliases: tuple[str, ...] = ()
    step: int = 0
    #: how it did on held-out folds (``HELD_OUT_BETTER``, ``TRAINING_ONLY``; "" when not checked) and the held-out
    #: rms before and after adding it (µm)
    heldout: str = ""
    heldout_rms: tuple[float, float] | None = None
    #: the screen's first-order prediction of ``rms_after`` (a proposal's ``rms_after`` is that of a refit)
    predicted_rms_after: float | None = None

    #: the other candidates of its group (they and this one explain > 98 % of each other: see ``groups``), simplest
    #: first, and the group's best ΔBIC
    group: tuple[str, ...] = ()
    group_delta_bic: float | None = None
    #: the standard test that would tell the group apart (``machinedsl plan``), "" if none is known
    separate_by: str = ""


    def to_json(self) -> dict:
        c = self.candidate
        out = {"term": c.term, "model": c.model, "name": c.name, "snippet": c.snippet, "rms_after": self.rms_after,
               "p_value": self.p_value, "delta_bic": self.delta_bic, "aliases": list(self.aliases),
               "significant": self.significant, "kind": c.kind, "cause": c.cause, "dof": self.dof,
               "effect_rms": self.effect_rms, "searched": c.searched, "heldout": self.heldout,
               "heldout_rms_before": self.heldout_rms[0] if self.heldout_rms else None,
               "heldout_rms_after": self.heldout_rms[1] if self.heldout_rms else None,
               "predicted_rms_after": (self.predicted_rms_after if self.predicted_rms_after is not None
                                       else self.rms_after), "sensor": c.sensor}
        if self.step:
            out.update(group=list(self.group), group_delta_bic=self.group_delta_bic, separate_by=self.separate_by)
        return out


@dataclass(frozen=True)
class AliasedCandidate:
    candidate: Candidate
    reason: str

    def to_json(self) -> dict:
        c = self.candidate
        return {"term": c.term, "model": c.model, "name": c.name, "snippet": c.snippet, "kind": c.kind,
                "reason": self.reason}


@dataclass(frozen=True)
class Diagnosis:
    """The result of ``diagnose``; ``to_json`` is the ``--json`` output documented in docs/identify.md."""

    fit: FitResult = field(repr=False)
    rms: float
    noise: float
    noise_source: str
    missing: tuple[Scored, ...]
    candidates: tuple[Scored, ...]
    aliased: tuple[AliasedCandidate, ...]
    where: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    #: each file's (instrument's) own noise and whether its residual is at it (:mod:`~machinedsl.identify.file_noise`)
    files: tuple[FileNoise, ...] = ()
    #: what each declared sensor explains among the missing effects (:mod:`~machinedsl.identify.sensor_findings`)
    sensors: tuple[SensorFinding, ...] = ()

    @property
    def verdict(self) -> str:
        """"missing effect" when a candidate is missing or a file's residual is not at its own noise, else
        "consistent with noise"."""
        if not self.fit.enough_data:
            return self.fit.not_enough_data()
        return "missing effect" if self.missing or self.off_noise else "consistent with noise"

    @property
    def off_noise(self) -> tuple[FileNoise, ...]:
        """The files whose residual is not at their own noise."""
        return tuple(f for f in self.files if not f.at_noise)

    def to_json(self) -> dict:
        return finite({"machine": self.fit.machine.name, "data": self.fit.problem.meas.path, "rms": self.rms,
                "noise": self.noise if self.fit.enough_data else None, "noise_source": self.noise_source,
                "verdict": self.verdict,
                "missing": [s.to_json() for s in self.missing],
                "candidates": [s.to_json() for s in self.candidates],
                "aliased": [a.to_json() for a in self.aliased], "where": list(self.where),
                "warnings": list(self.warnings), "files": [f.to_dict() for f in self.files],
                "sensors": [f.to_json() for f in self.sensors],
                "groups": [{"name": s.candidate.label, "members": list(s.group), "delta_bic": s.group_delta_bic,
                            "separate_by": s.separate_by} for s in self.missing]})


def augmented(machine: Machine, cands: list[Candidate], terms: tuple[str, ...] = ()) -> Machine:
    """The machine with every new candidate term, and each of ``terms`` it lacks, added as ``const`` (for their
    first-order columns)."""
    have = {t.name for t in machine.terms}
    new = sorted({c.term for c in cands if c.new_term} | {t for t in terms if t not in have})
    if not new:
        return machine
    return extend(machine, [errors_block([term_statement(t, "=", ModelCall("const"))]) for t in new])


def repeat_noise(problem: Problem, residual: np.ndarray) -> tuple[float, int]:
    """Pooled std of residuals at repeated points (same line, component and inputs but time), and its dof."""
    group = problem.repeats
    if not len(group):
        return float("nan"), 0
    count = np.bincount(group)
    mean = np.bincount(group, residual) / count
    ss = float(np.sum((residual - mean[group]) ** 2))
    dof = int(np.sum(count - 1))
    return (float(np.sqrt(ss / dof)) if dof else float("nan")), dof


def _where(problem: Problem, residual: np.ndarray) -> list[str]:
    """Plain words on where the residuals are large: the strongest structure along an axis, by approach
    direction or in time (binned means), and the worst points."""
    meas, obs, machine = problem.meas, problem.obs, problem.machine
    found: list[tuple[float, str]] = []
    total = float(np.mean(residual**2)) if obs.n else 0.0
    for label in dict.fromkeys(obs.label):
        for axis in list(machine.axis_names) + (["t"] if "t" in meas.inputs else []):
            sel = (obs.label == label) & (problem.moving(axis) if axis != "t" else True)
            q = meas.inputs[axis][obs.row[sel]]
            r = residual[sel]
            if len(r) < 6 or np.ptp(q) <= 0:
                continue
            edges = np.unique(np.quantile(q, np.linspace(0, 1, 9)))
            which = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, len(edges) - 2)
            means = np.array([r[which == b].mean() if np.any(which == b) else 0.0 for b in range(len(edges) - 1)])
            explained = float(np.sum([np.sum(which == b) * means[b] ** 2 for b in range(len(means))]) / obs.n)
            slope, icpt = np.polyfit(q, r, 1)
            linear_part = float(np.sum((slope * q + icpt) ** 2) / obs.n)
            unit = "s" if axis == "t" else machine.units.position_unit(machine.axis(axis).kind)
            if linear_part > 0.6 * explained:
                per, factor = ("um/m", 1000.0) if unit == "mm" else (f"um/{unit}", 1.0)
                text = f"{label} {'grows' if slope > 0 else 'falls'} with {axis} ({slope * factor:+.3g} {per})"
            else:
                text = (f"{label} varies along {axis}: binned means from {means.min():+.3g} to {means.max():+.3g} um")
            found.append((explained, text))
            d = meas.inputs.get(f"dir_{axis}")
            if d is not None:
                dd = d[obs.row[sel]]
                if np.any(dd > 0) and np.any(dd < 0):
                    half = 0.5 * (r[dd > 0].mean() - r[dd < 0].mean())
                    found.append((half**2 * len(r) / obs.n,
                                  f"{label} differs by approach direction of {axis}: {half:+.3g} um moving +, "
                                  f"{-half:+.3g} um moving -"))
    out = []
    if found and total > 0:
        share, text = max(found)
        if share > 0.05 * total:
            out.append(f"{text} ({100 * share / total:.0f} % of the residual variance)")
    if obs.n:
        worst = np.argsort(-np.abs(residual))[: min(5, obs.n)]
        rows = obs.row[worst]
        parts = ", ".join(f"{a} = {meas.inputs[a][rows[0]]:.4g}" for a in machine.axis_names if np.ptp(meas.inputs[a]) > 0)
        out.append(f"largest residual {np.abs(residual[worst[0]]):.3g} um ({obs.label[worst[0]]}) at {parts}")
    return out


@dataclass
class _Search:
    """The state of the forward selection: the screen of the candidates, the residual left (µm, outside offsets,
    model and the effects chosen), its degrees of freedom, and the held-out design of the model so far."""

    problem: Problem
    source: CandidateColumns
    screen: Screen
    model: ModelSpan
    r: np.ndarray
    dof: int
    result: FitResult
    folds: int
    heldout: HeldOut | None = None  # made when a first candidate is to be checked
    chosen_bases: list[np.ndarray] = field(default_factory=list)
    estimates: dict = field(default_factory=dict)  # label -> continuous.Estimate

    def heldout_rms(self, j: int) -> float:
        """The held-out rms with candidate j added; an estimated one is estimated again on each training set."""
        estimate = self.estimates.get(self.source.candidates[j].label)
        return self.held_out().rms(estimate.refound if estimate is not None else self.candidate_columns(j))

    def held_out(self) -> HeldOut:
        """The held-out design of the model so far (the fit's kept columns and the effects chosen)."""
        if self.heldout is None:
            kept, result = list(self.result.kept), self.result
            a = self.problem.design(result.x)[0][:, kept]
            self.heldout = HeldOut.of(a, result.residual + a @ result.x[kept], fold_ids(self.problem, self.folds))
        return self.heldout

    @property
    def rss(self) -> float:
        return float(self.r @ self.r)

    def noise(self, repeats: tuple[float, int]) -> float:
        """The noise that judges practical size: from repeated points when they have 10 dof, else the residual's."""
        return repeats[0] if repeats[1] >= 10 else float(np.sqrt(self.rss / max(self.dof, 1)))

    def candidate_columns(self, j: int) -> np.ndarray:
        return self.problem.obs.project(self.source.columns(j), copy=False)

    def add(self, j: int) -> tuple[dict[int, int], dict[int, float]]:
        """Take candidate j into the model. Returns the directions each active candidate added before, and the
        fraction of them that j explains."""
        self.screen.active.remove(j)
        dims = {i: self.screen.adds(i) for i in self.screen.active}
        basis = self.screen.orthonormal(j, self.model, self.chosen_bases)
        fraction = self.screen.remove(basis, self.r, self.model, self.chosen_bases)
        self.chosen_bases.append(basis)
        self.r = self.r - basis @ (basis.T @ self.r)
        self.dof -= basis.shape[1]
        return dims, fraction


def diagnose(machine: Machine, meas: Measurements, result: FitResult | None = None,
             candidates: list[Candidate] | None = None, progress=None, folds: int = K_FOLDS) -> Diagnosis:
    """Rank the candidate effects (see the module docstring); ``folds``: k of the held-out check."""
    problem = Problem(machine, meas) if result is None else result.problem
    if isinstance(problem.first_order, PointModels):  # the candidates' columns are the first tool's
        raise MachineDSLError(f"{problem.meas.path}: diagnose does not score candidates on several tool points yet "
                              "(a point column naming other tools) — fit and evaluate do; diagnose one point's rows "
                              "(docs/identify.md)")
    result = result or fit_problem(problem)
    if not result.enough_data:  # nothing to judge candidates against: say so, never "consistent with noise"
        return Diagnosis(result, result.rms_after, float("nan"), result.not_enough_data(), (), (), (),
                         (), tuple(result.warnings))
    search, aliased = _open_search(problem, result, candidates, progress, folds)
    missing, final = _select(search)
    missing, refit = _refit(machine, meas, missing)
    noise_rep, rep_dof = repeat_noise(problem, search.r)
    if rep_dof >= 10:
        noise, source_text = noise_rep, f"repeated points ({rep_dof} dof)"
    else:
        noise = float(np.sqrt(search.rss / max(search.dof, 1)))
        source_text = f"residual of the fit{' and the missing effects' if missing else ''} ({search.dof} dof)"
    if any(s.group for s in missing):  # the standard tests that would tell each group apart (machinedsl plan)
        from machinedsl.identify.plan import separating_tests

        apart = separating_tests(Diagnosis(result, result.rms_after, noise, source_text, tuple(missing), (), ()),
                                 candidates={c.label: c for c in search.source.candidates})
        missing = [replace(s, separate_by=apart.get(s.candidate.label, "")) for s in missing]
    final.update({s.candidate.label: s for s in missing})
    ranked = sorted(final.values(), key=lambda s: (not s.significant, s.step if s.significant else 0, s.delta_bic))
    return Diagnosis(result, result.rms_after, noise, source_text, tuple(missing), tuple(ranked), tuple(aliased),
                     tuple(_where(problem, result.residual)), tuple(result.warnings) + tuple(search.source.skipped),
                     _files(problem, result), sensor_findings(machine, [s.candidate for s in missing], refit))


def _files(problem: Problem, result: FitResult) -> tuple[FileNoise, ...]:
    """Each file's own noise and whether the fit's residual is at it."""
    obs = problem.obs
    share = (obs.n_nuisance + len(result.kept)) / max(obs.n, 1)
    return file_noise([p.path for p in problem.parts], [p.n_values for p in problem.parts], problem.obs_file,
                      result.residual, problem.repeats, problem.given_sigma, share, ALPHA)


def _open_search(problem: Problem, result: FitResult, candidates: list[Candidate] | None, progress,
                 k: int) -> tuple[_Search, list[AliasedCandidate]]:
    """The candidates (the library, or the caller's, and the estimated ones) screened against the fit's residual."""
    machine, meas, obs = problem.machine, problem.meas, problem.obs
    duration = float(np.ptp(meas.inputs["t"])) if "t" in meas.inputs else 0.0
    cands = candidates if candidates is not None else library(machine, duration)
    aug = augmented(machine, cands, tuple(family_terms(machine)) + tuple(sensor_terms(machine)))
    term_columns = obs.design(FirstOrderModel(aug).columns(problem.inputs))  # (n_obs, K)
    term_index = {t.name: i for i, t in enumerate(aug.terms)}
    a = problem.design(result.x)[0]
    model = ModelSpan.of(a, result.kept, problem.gram(result.x))
    # the residual in the complement of offsets and model (the exact-chain residual is so only to first order)
    r = model.remove(obs.project(result.residual))
    estimates = estimated_candidates(problem, term_columns, term_index, model, r, cands)
    lags, lagged_columns = sensor_estimates(problem, term_columns, term_index, model, r)
    estimates += lags
    source = CandidateColumns(problem, term_columns, term_index, cands + [e.candidate for e in estimates],
                              lagged_columns)
    screen = Screen.open(source, model, r, progress)
    aliased = [AliasedCandidate(source.candidates[j], _alias_reason(screen, j, problem, source.candidates[j]))
               for j in range(len(source.candidates)) if not screen.adds(j)]
    search = _Search(problem, source, screen, model, r, result.dof, result, k,
                     estimates={e.candidate.label: e for e in estimates})
    return search, aliased


def _select(search: _Search) -> tuple[list[Scored], dict[str, Scored]]:
    """Forward selection: the best significant candidate that also lowers the held-out error is added, the rest
    re-scored, until none passes; one that lowers the training fit only is marked so and passed over."""
    source, screen = search.source, search.screen
    m_tests = max(sum(source.candidates[j].searched for j in screen.active), 1)
    n = search.problem.obs.n
    repeats = repeat_noise(search.problem, search.r)
    missing: list[Scored] = []
    final: dict[str, Scored] = {}
    for step in range(1, MAX_STEPS + 1):
        noise = search.noise(repeats)
        scored = {j: _score(source.candidates[j], screen.explained(j), screen.adds(j), search.rss, search.dof, n,
                            m_tests, noise) for j in screen.active}
        final.update({s.candidate.label: s for s in scored.values()})
        passing = sorted((j for j, s in scored.items() if s.significant),
                         key=lambda j: (round(scored[j].delta_bic, 3), kind_rank(source.candidates[j].kind),
                                        scored[j].p_value))
        chosen = None
        before = search.held_out().rms() if passing else 0.0
        for j in passing:
            after = search.heldout_rms(j)
            if after < before:
                chosen = (j, search.held_out().with_columns(search.candidate_columns(j)), after)
                break
            final[source.candidates[j].label] = replace(scored[j], significant=False, heldout=TRAINING_ONLY,
                                                         heldout_rms=(before, after))
            screen.active.remove(j)
        if chosen is None:
            break
        j_best, trial, after = chosen
        dims, fraction = search.add(j_best)
        search.heldout = trial
        # the group that explains what j_best does, named by its simplest reading (its span goes through j_best's)
        group = choose(j_best, source.candidates, {j: s.dof for j, s in scored.items()},
                       {j: s.significant for j, s in scored.items()}, mutual(fraction, dims, scored[j_best].dof),
                       {j: s.delta_bic for j, s in scored.items()})
        best = scored[group.named]
        if group.named in screen.active:
            screen.active.remove(group.named)
        aliases = tuple(source.candidates[j].label for j, f in [*fraction.items(), (j_best, 1.0)]
                        if f > SAME_EFFECT and j != group.named)
        held = (HELD_OUT_BETTER, (before, after))
        missing.append(replace(best, significant=True, aliases=aliases, step=step, heldout=held[0], heldout_rms=held[1],
                               group=tuple(source.candidates[j].label for j in group.members),
                               group_delta_bic=scored[j_best].delta_bic))
        if group.named != j_best:  # as good as the one named, listed with its group
            final[source.candidates[j_best].label] = replace(scored[j_best], step=step, heldout=held[0],
                                                             heldout_rms=held[1])
    return missing, final


#: how a proposal did on the held-out folds
HELD_OUT_BETTER = "lowers the held-out error"
TRAINING_ONLY = "fits the training data only"
#: the exact chain refits a proposal up to this many measured values (beyond: a first-order refit)
EXACT_REFIT_VALUES = 20000


def _refit(machine: Machine, meas, missing: list[Scored]) -> tuple[list[Scored], FitResult | None]:
    """Each proposal's ``rms_after`` from an actual refit of the model with it and the ones before it added
    (through the exact chain; first order beyond ``EXACT_REFIT_VALUES``); the screen's value is kept as
    ``predicted_rms_after``. Also the last refit (all proposals added; None without any)."""
    out = []
    refit = None
    for k, s in enumerate(missing):
        try:
            grown = extend(machine, combined_statements([m.candidate for m in missing[:k + 1]]))
        except MachineDSLError as exc:
            raise MachineDSLError(f"diagnose: the refit with {s.candidate.label} added to {machine.name} is no valid "
                                  f"machine ({exc}) — report this candidate") from exc
        problem = Problem(grown, meas)
        refit = fit_problem(problem, exact=problem.obs.n <= EXACT_REFIT_VALUES)
        out.append(replace(s, rms_after=refit.rms_after, predicted_rms_after=s.rms_after))
    return out, refit


def combined_statements(candidates) -> list:
    """The statements adding ``candidates`` together: a candidate on a term an earlier one already models is added
    with ``+=`` (two new models of one term are one term with two models, never a term assigned twice)."""
    seen: set[str] = set()
    out = []
    for c in candidates:
        op = "+=" if c.term in seen else c.op
        seen.add(c.term)
        out.append(errors_block([term_statement(c.term, op, c.call)]))
    return out


def _alias_reason(screen: Screen, j: int, problem, candidate) -> str:
    """Why these data cannot judge a candidate, in the user's terms: which axis never moved, which approach
    direction or time is missing, or which part of the model it acts like."""
    raw = screen.scale[j]
    inputs, rows, axis = problem.meas.inputs, problem.obs.row, candidate.axis
    moves = candidate.call.of is None  # a model of a sensor needs the sensor to change, not the axis to move
    if moves and not candidate.is_location and axis in inputs and np.ptp(inputs[axis][rows]) == 0:
        unit = problem.machine.units.position_unit(problem.machine.axis(axis).kind)
        return f"{axis} never moved in these data (always at {inputs[axis][rows][0]:g} {unit}): they cannot see it"
    if len(raw) and not np.any(raw > 1e-12 * (1 + raw.max())):
        return _unseen_reason(problem, candidate)
    lacking = _lacking_input(problem, candidate)  # one direction or no time: a constant the offsets take
    if lacking:
        return lacking
    same_axis = [t.name for t in problem.machine.terms if t.axis == candidate.axis and t.name != candidate.term]
    like = f"{', '.join(same_axis[:4])} and the instrument offsets" if same_axis else "the instrument offsets"
    return f"acts like {like} on these data: they cannot tell it from what the model already has"


def _lacking_input(problem, candidate, basis=None) -> str:
    """The plain cause when a candidate needs an input the data do not vary: a reversal error where every point was
    approached from one direction, a growth with time where time never changed; "" otherwise."""
    inputs, rows, axis = problem.meas.inputs, problem.obs.row, candidate.axis
    direction = f"dir_{axis}"
    basis = candidate_expressions(problem, candidate) if basis is None else basis
    if any(f.has(DIRECTION) for f in basis) and (direction not in inputs or np.ptp(inputs[direction][rows]) == 0):
        return f"every point of {axis} was approached from one direction: a reversal error cannot show"
    if any(f.has(TIME) for f in basis) and ("t" not in inputs or np.ptp(inputs["t"][rows]) == 0):
        return "the data hold no time (no t column, or t never changed): growth with time cannot show"
    sensor = candidate.sensor
    if sensor is not None and sensor in inputs and np.ptp(inputs[sensor][rows]) == 0:
        unit = problem.machine.sensor(sensor).unit
        return (f"{sensor} never changed in these data (always {inputs[sensor][rows][0]:g} {unit}): they cannot see "
                "what it explains")
    return ""


def _unseen_reason(problem, candidate) -> str:
    """A candidate that is zero at every measured point: the plain cause."""
    axis = candidate.axis
    basis = candidate_expressions(problem, candidate)  # what the model says it is: of direction, time, periodic

    def uses(*what) -> bool:
        return any(f.has(*what) for f in basis)

    lacking = _lacking_input(problem, candidate, basis)
    if lacking:
        return lacking
    if uses(sp.sin, sp.cos):
        return (f"the measured positions of {axis} all sit at the same phase of this cycle (their spacing is a "
                "multiple of its period): these data cannot see it")
    labels = set(np.unique(problem.obs.label.astype(str)).tolist())
    measured = ", ".join(sorted(labels))
    c = {"A": "x", "B": "y", "C": "z"}.get(candidate.component, candidate.component.lower())
    if candidate.component in "XYZ" and f"e{c}" in labels:
        return "zero at every measured point: these data cannot see it"
    if candidate.component in "XYZ":
        return f"it moves the tool along {c}, which no measured component ({measured}) sees at these points"
    return f"it turns about {c}, which moves none of the measured components ({measured}) at these points"


def _score(cand: Candidate, explained: float, k: int, rss: float, dof: int, n: int, m_tests: int,
           noise: float) -> Scored:
    """The score test of a candidate that explains ``explained`` µm² of ``rss`` with ``k`` new directions."""
    explained = min(explained, rss)
    after = rss - explained
    lm = max(dof, 1) * explained / rss if rss > 0 else 0.0
    p = float(stats.chi2.sf(lm, k))
    p_adj = min(1.0, p * m_tests)
    dbic = float(n * np.log(max(after, 1e-300) / rss) + k * np.log(n)) if rss > 0 else 0.0
    effect = float(np.sqrt(explained / n))
    significant = bool(p_adj < ALPHA and dbic < BIC_GATE and effect >= PRACTICAL * noise)
    return Scored(cand, k, float(np.sqrt(after / n)), p_adj, dbic, effect, significant)
