"""``machinedsl plan``: which standard tests to measure next.

The candidates are the standard tests of :mod:`machinedsl.measure.catalogue` (ISO 230-2 lines, ISO 230-4 circles,
ISO 230-6 diagonals, a tracker grid, R-test poses, random poses), each with its instrument's σ. Their information
adds up (:mod:`machinedsl.identify.separation`), so a set of tests is judged without simulating anything:

- **without data**: the goal is every parameter of the model identifiable (the fit's rank and alias rule) with the
  standard error of its effect — its standard error times its RMS effect per unit over the tests' poses — at most
  ``target`` µm. Parameters that no combination of the tests can identify (all of them together leave them aliased
  or unseen: the kinematics, not the plan) are named and left out of the goal;
- **with data**: ``diagnose`` runs on the data; the goals are the groups it finds (candidates that explain > 98 % of
  each other) told apart — the group's first candidate, at the size the data show it, told from each member the
  catalogue can tell it from by a χ² difference of at least :data:`~machinedsl.identify.separation.SEPARATED` σ
  (:func:`~machinedsl.identify.separation.pair_separation`) — and the parameters the data leave aliased or unseen
  made identifiable. Members no test of the catalogue tells apart are searched for in the parametrised families
  (:func:`~machinedsl.measure.catalogue.parametrised`: a line at any held position, read along any axis; a circle
  of any radius): the test that would is named (a finding, the goal not met); members that no position reading
  tells apart at all (a structural alias) are named and left out of the goal.

Tests are chosen by what they determine together: the fewest that meet a new goal — one test, else a pair of any
two, else a triple of the best eight — (ties: the higher rank, the fewer rows, the smaller remaining shortfall —
the sum of log(effect std / target) and of log(SEPARATED / separation) —, the wider margin); when none meets a new
goal, the single test that raises the rank or lowers the shortfall most; until every goal is met, ``max_tests``
are chosen, or no test helps. A machine file with no free parameter (a calibrated one) is planned for
re-identifying every parameter.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from machinedsl.errors import MachineDSLError
from machinedsl.identify.candidates import Candidate
from machinedsl.identify.fit import fit_problem
from machinedsl.identify.problem import Problem
from machinedsl.identify.separation import (
    SEPARATED,
    Information,
    combine,
    identifiability,
    information,
    mimicry,
    pair_separation,
)
from machinedsl.kinematics.context import Context
from machinedsl.language.edit import without_values
from machinedsl.measure import Measurements
from machinedsl.measure.catalogue import NOISE, StandardTest, catalogue, parametrised
from machinedsl.model import Machine

#: the default goal for the standard error of each parameter's effect, µm
TARGET_UM = 1.0
MAX_TESTS = 8


@dataclass(frozen=True)
class ChosenTest:
    """One test of the plan, in the order chosen: the parameters it makes identifiable (to the target), the groups
    it tells apart, and the expected standard error (parameter units) of those parameters once it is added."""

    test: StandardTest = field(repr=False)
    identifies: tuple[str, ...]
    separates: tuple[str, ...]
    expected_std: dict[str, float]
    together: tuple[str, ...] = ()  # the tests chosen with it, which meet those goals only together

    def to_dict(self) -> dict:
        t = self.test
        return {"name": t.name, "kind": t.kind, "instrument": t.instrument, "sigma": t.sigma, "rows": t.n_rows,
                "identifies": list(self.identifies), "separates": list(self.separates),
                "together_with": list(self.together), "expected_std": dict(self.expected_std)}


@dataclass(frozen=True)
class GroupState:
    """A group of candidates (named by its simplest reading) and how well the data, then data and plan, tell its
    first one from the members the catalogue can tell it from (σ of the χ² difference at the size the data show
    it: :func:`~machinedsl.identify.separation.pair_separation`); ``separated_by``: the tests that tell it apart
    (``("the data",)`` when the data already do); ``would``: when no test of the catalogue does, the tests of the
    parametrised families (a line at any held position, read along any axis; a circle of any radius) that would."""

    name: str
    members: tuple[str, ...]
    separation: float
    separated: bool
    separated_by: tuple[str, ...] = ()
    would: tuple[str, ...] = ()
    alike: tuple[str, ...] = ()  # members no test of the catalogue or the families tells from the first one

    def to_dict(self) -> dict:
        return {"name": self.name, "members": list(self.members), "separation": self.separation,
                "separated": self.separated, "separated_by": list(self.separated_by), "would": list(self.would),
                "alike": list(self.alike)}

    def finding(self) -> str:
        """What tells the group apart, what would where the catalogue does not, and what acts alike in every test."""
        apart = [m for m in self.members if m not in self.alike]
        out = []
        if apart and self.separated_by:
            out.append(f"{' + '.join(self.separated_by)} tells {self.name} from {', '.join(apart)} apart "
                       f"(separation {self.separation:.3g} sigma)")
        elif apart and not self.would:
            out.append(f"{self.name} and {', '.join(apart)}: not told apart within the chosen tests")
        if self.would:
            out.append(f"nothing in the catalogue separates {self.name} from {', '.join(apart)}; measure "
                       f"{' + '.join(self.would)} (a test outside the catalogue: docs/identify.md, plan)")
        if self.alike:
            out.append(f"{self.name} and {', '.join(self.alike)} act alike at the tool in every line, circle and "
                       f"standard test: no position reading tells them apart")
        return "; ".join(out)


@dataclass(frozen=True)
class Plan:
    """What ``plan`` proposes (the API's :class:`~machinedsl.results.PlanResult` adds its text and ``--json``)."""

    machine: str
    data: tuple[str, ...]
    tests: tuple[ChosenTest, ...]
    target_um: float
    all_free: bool
    expected_std: dict[str, float]
    effect_std_um: dict[str, float]
    unidentifiable: dict[str, str]  # parameter -> why no standard test identifies it
    unidentified_before: tuple[str, ...]
    unidentified_after: tuple[str, ...]
    groups_before: tuple[GroupState, ...]
    groups_after: tuple[GroupState, ...]
    goals_met: bool
    n_catalogue: int
    planned: Machine | None = field(default=None, repr=False)  # the machine the tests are laid out for
    #: a goal the catalogue cannot meet however many tests are chosen (a finding: ``plan`` exits 1)
    short: bool = False

    def poses_text(self) -> str:
        """NEXT.csv: the chosen tests' poses, value cells empty (:mod:`machinedsl.measure.poses`)."""
        from machinedsl.measure.poses import poses_csv

        return poses_csv(self.planned, self.chosen, ", ".join(t.name for t in self.chosen))

    def gcode_text(self, feed: float = 500.0, dwell: float = 2.0, path: str = "NEXT.csv") -> str:
        """A G-code program through the poses (:mod:`machinedsl.measure.program`); ``feed`` length units/min,
        ``dwell`` s; a refusal names the row of ``path`` (the planned file as :meth:`poses_text` writes it)."""
        from machinedsl.measure.catalogue import joined_inputs
        from machinedsl.measure.poses import FIRST_ROW_LINE
        from machinedsl.measure.program import gcode_program

        where = [f"{path}:{FIRST_ROW_LINE + i}" for i in range(self.rows)]
        return gcode_program(self.planned, joined_inputs(self.planned, self.chosen), feed, dwell,
                             f"{len(self.tests)} tests for {self.machine}", where)

    @property
    def rows(self) -> int:
        return sum(c.test.n_rows for c in self.tests)

    @property
    def chosen(self) -> tuple[StandardTest, ...]:
        return tuple(c.test for c in self.tests)


@dataclass(frozen=True)
class _Goals:
    params: tuple[int, ...]  # parameter indices that must end kept (and within target when ``std_goal``)
    std_goal: bool
    groups: tuple[tuple[int, ...], ...]  # candidate indices per group
    energy: tuple[float, ...] = ()  # whitened energy of each group's first candidate's signal in the data
    data: np.ndarray | None = None  # the data's factor


def _state(info: Information, factor: np.ndarray, raw: np.ndarray, goals: _Goals, target: float, std: bool = False):
    p = info.n_params
    ident = identifiability(factor[:, :p], raw[:p], info.priority, info.rms[:p], aliases=False,
                            std=std or goals.std_goal)
    effect = ident.std * info.rms[:p]
    met = {k for k in goals.params if k in ident.kept and (not goals.std_goal or effect[k] <= target)}
    seps = [pair_separation(factor, goals.data, info, list(g), e) for g, e in zip(goals.groups, goals.energy)]
    shortfall = sum(np.log(max(effect[k] / target, 1.0)) for k in goals.params if k in ident.kept) \
        if goals.std_goal else 0.0
    shortfall += sum(np.log(SEPARATED / max(s, 1e-9)) for s in seps if s < SEPARATED)
    score = (len(met) + sum(s >= SEPARATED for s in seps), len(ident.kept), -round(float(shortfall), 9))
    return score, ident, effect, met, seps


#: how many tests of the catalogue are considered together when no fewer meet a new goal (pairs of all of them,
#: triples of the :data:`WIDE` best single ones)
LOOK_AHEAD = 3
WIDE = 8


def _best_option(info: Information, nd: int, factor: np.ndarray, raw: np.ndarray, goals: _Goals, target: float,
                 tests: tuple[StandardTest, ...], used: set[int], room: int, score):
    """The tests to add next, together: the fewest that meet a new goal (a single test, else a pair, else a triple
    of the best single ones: what a set determines together, not one test at a time), ties broken by the higher
    rank, the fewer rows, the smaller shortfall, the wider margin of the separations; else the single test that
    raises the score most (rank, shortfall), then the fewer rows. None: nothing helps."""
    free = [t for t in range(len(tests)) if t not in used]

    def trial(option: tuple[int, ...]):
        f = combine([factor] + [info.factor[nd + t] for t in option])
        r = raw + sum(info.raw[nd + t] for t in option)
        return _state(info, f, r, goals, target)

    singles = {t: trial((t,)) for t in free}
    if not singles:
        return None

    def key(option, result):  # goals, rank, then the cheaper, then the nearer the goals, then the wider margin
        (goals_met, rank, shortfall), seps = result[0], result[4]
        margin = sum(np.log(min(max(s, 1e-9), 1e6)) for s in seps)
        return goals_met, rank, -sum(tests[t].n_rows for t in option), shortfall, round(float(margin), 6)

    ranked = sorted(singles, key=lambda t: (singles[t][0], -tests[t].n_rows), reverse=True)
    best = max(singles, key=lambda t: key((t,), singles[t]))
    if singles[best][0][0] > score[0]:
        return (best,), singles[best]
    best = ranked[0]
    for size in range(2, min(LOOK_AHEAD, room) + 1):
        pool = free if size == 2 else ranked[:WIDE]
        found = None
        for option in itertools.combinations(pool, size):
            result = trial(option)
            if result[0][0] > score[0] and (found is None or key(option, result) > key(*found)):
                found = (option, result)
        if found is not None:
            return found
    return ((best,), singles[best]) if singles[best][0] > score else None


def _would(info: Information, family: Information, base: np.ndarray, data: np.ndarray, members: list[int],
           energy: float, tests: tuple[StandardTest, ...]) -> tuple[str, ...]:
    """The fewest tests of the parametrised families (``family``: their information, files in the order of
    ``tests``) that, added to ``base``, tell the group ``members`` apart: one, else two of the fifteen best; ()
    when none do."""
    def sep(option) -> float:
        return pair_separation(combine([base] + [family.factor[t] for t in option]), data, info, members, energy)

    single = [sep((t,)) for t in range(len(tests))]
    order = list(np.argsort(single)[::-1])
    if order and single[order[0]] >= SEPARATED:
        return (tests[order[0]].name,)
    best = None
    for option in itertools.combinations(order[:15], 2):
        value = sep(option)
        if value >= SEPARATED and (best is None or value > best[0]):
            best = (value, option)
    return tuple(tests[t].name for t in best[1]) if best else ()


def _reach(planned: Machine, info: Information, group_cands, index, energy, data, noise, seed: int, first_order,
           complete: bool = True):
    """Per group: the candidates (indices, the group's first one first) that the data and every test of the
    catalogue together tell apart from the first one — the plan's goal —; the tests of the parametrised families
    that would tell the others apart (by name; () when none); those that act alike at the tool in every reading of
    position (the data, the catalogue and the families explain the first one's signal exactly with them: a
    structural alias; ``complete``: the catalogue is whole, its random poses enough to tell)."""
    everything = combine(list(info.factor))
    reach, would, alike = [], [], []
    family_tests = family = every_family = None
    for g, e in zip(group_cands, energy):
        idx = [index[c.label] for c in g]
        head = idx[0]
        near = [m for m in idx[1:] if pair_separation(everything, data, info, [head, m], e) >= SEPARATED]
        same = [m for m in idx[1:] if complete and mimicry(everything, data, info, head, m) < STRUCTURAL]
        rest = [m for m in idx[1:] if m not in near and m not in same]
        far: list[int] = []
        if rest:
            if family is None:
                family_tests = parametrised(planned, noise, seed, first_order.context.exact)
                family = information(planned, [t.measurements(planned) for t in family_tests],
                                     [t.sigma for t in family_tests], index_labels(index, group_cands),
                                     first_order)
                every_family = combine([everything] + list(family.factor))
            same += [m for m in rest if mimicry(every_family, data, info, head, m) < STRUCTURAL]
            far = [m for m in rest if m not in same
                   and pair_separation(every_family, data, info, [head, m], e) >= SEPARATED]
        reach.append(tuple([head] + near))
        would.append(_would(info, family, everything, data, [head] + far, e, family_tests) if far else ())
        alike.append(tuple(same))
    return reach, would, alike


#: a member whose mimicry of the group's first candidate is below this, with every test, is a structural alias
STRUCTURAL = 1e-6


def index_labels(index, group_cands):
    """The candidates of the groups, once each, in the order of ``index``."""
    by_label = {c.label: c for g in group_cands for c in g}
    return [by_label[label] for label in index]


def _why(full, k: int, symbols: tuple[str, ...]) -> str:
    if k in full.unobservable:
        return "not observable at the tool point by any standard test"
    others = [symbols[i] for i, _ in full.aliases.get(k, [])]
    return f"aliased with {', '.join(others)} in every standard test" if others else "aliased in every standard test"


def plan(machine: Machine, data: list[Measurements] | tuple[Measurements, ...] = (), max_tests: int = MAX_TESTS,
         noise: dict[str, float] | None = None, target: float = TARGET_UM, seed: int = 0,
         diagnosis=None, kinds: tuple[str, ...] | None = None) -> Plan:
    """The fewest standard tests that meet the goals (module docstring); ``noise``: σ (µm) by kind or test name;
    ``target``: µm; ``diagnosis``: the data's diagnosis if already made; ``kinds``: only tests of these kinds (the
    instruments at hand, keys of :data:`~machinedsl.measure.catalogue.NOISE`; default all)."""
    if max_tests < 1:
        raise MachineDSLError(f"--max-tests must be at least 1, not {max_tests}")
    if not (np.isfinite(target) and target > 0):
        raise MachineDSLError(f"--target must be a positive number of um, not {target:g}")
    all_free = not any(p.value is None for p in machine.parameters)
    planned = without_values(machine) if all_free else machine
    first_order = Context(planned).first_order()
    tests = catalogue(planned, noise, seed, first_order.context.exact)
    if kinds is not None:
        unknown = sorted(set(kinds) - set(NOISE))
        if unknown:
            raise MachineDSLError(f"--only {unknown[0]}: no such kind of test — kinds: {', '.join(NOISE)}")
        tests = tuple(t for t in tests if t.kind in kinds)
    data = list(data)
    group_cands: list[list[Candidate]] = []
    energy: list[float] = []
    unidentified: list[str] = []
    sigma_data: list[float] = []
    if data:
        from machinedsl.identify.diagnose import diagnose

        d = diagnosis if diagnosis is not None else diagnose(
            planned, data, fit_problem(Problem(planned, data, first_order)))
        by_label = {s.candidate.label: s.candidate for s in d.candidates}
        # a sensor's effect: the catalogue's tests, at a constant temperature, tell it from nothing
        heads = [s for s in d.missing if s.group and s.candidate.sensor is None]
        group_cands = [[s.candidate] + [by_label[m] for m in s.group if m in by_label and by_label[m].sensor is None]
                       for s in heads]
        ident = d.fit.identifiability
        unidentified = list(dict.fromkeys([names[0] for names in ident["aliased"]] + list(ident["not_observable"])))
        sigma = d.noise if np.isfinite(d.noise) and d.noise > 0 else d.fit.sigma
        own = [f.noise for f in d.files] if len(d.files) == len(data) else []
        sigma_data = [float(v) if np.isfinite(v) and v > 0 else float(sigma) for v in own] or [float(sigma)] * len(data)
        n_values = d.fit.problem.obs.n
        energy = [s.effect_rms ** 2 * n_values / float(sigma) ** 2 for s in heads]  # whitened, as in the data
    flat = list(dict.fromkeys(c for g in group_cands for c in g))
    index = {c.label: k for k, c in enumerate(flat)}
    info = information(planned, data + [t.measurements(planned) for t in tests],
                       sigma_data + [t.sigma for t in tests], flat, first_order)
    nd, p = len(data), info.n_params
    symbols = info.symbols
    full = identifiability(combine(list(info.factor))[:, :p], info.raw.sum(0)[:p], info.priority, info.rms[:p])
    structural = sorted(set(full.held) | set(full.unobservable))
    if data:
        wanted = tuple(symbols.index(s) for s in unidentified if s in symbols and symbols.index(s) not in structural)
    else:
        wanted = tuple(k for k in range(p) if k not in structural)
    factor = combine(list(info.factor[:nd])) if nd else np.zeros(info.factor.shape[1:])
    raw = info.raw[:nd].sum(0) if nd else np.zeros(info.raw.shape[1:])
    reach, would, alike = _reach(planned, info, group_cands, index, energy, factor, noise, seed, first_order,
                                 kinds is None)
    goal_of = [g for g in range(len(group_cands)) if len(reach[g]) > 1]  # the groups the catalogue can tell apart
    goals = _Goals(wanted, not data, tuple(reach[g] for g in goal_of), tuple(energy[g] for g in goal_of), factor)
    score, ident, effect, met, seps = _state(info, factor, raw, goals, target)
    seps_before = seps
    n_goals = len(goals.params) + len(goals.groups)
    chosen: list[ChosenTest] = []
    used: set[int] = set()
    told: dict[int, tuple[str, ...]] = {g: ("the data",) for g, s in enumerate(seps) if s >= SEPARATED}
    while len(chosen) < max_tests and score[0] < n_goals:
        option = _best_option(info, nd, factor, raw, goals, target, tests, used, max_tests - len(chosen), score)
        if option is None:
            break
        picked, trial = option
        used.update(picked)
        factor = combine([factor] + [info.factor[nd + t] for t in picked])
        raw = raw + sum(info.raw[nd + t] for t in picked)
        new_score, ident, effect, new_met, new_seps = trial
        identifies = tuple(symbols[k] for k in sorted(new_met - met))
        newly = [g for g, (s0, s1) in enumerate(zip(seps, new_seps)) if s1 >= SEPARATED > s0]
        separates = tuple(flat[goals.groups[g][0]].label for g in newly)
        names = tuple(tests[t].name for t in picked)
        told.update({g: names for g in newly})
        for t in picked:
            chosen.append(ChosenTest(tests[t], identifies, separates,
                                     {symbols[k]: float(ident.std[k]) for k in sorted(new_met - met)},
                                     tuple(n for n in names if n != tests[t].name)))
        score, met, seps = new_score, new_met, new_seps
    score, ident, effect, met, seps = _state(info, factor, raw, goals, target, std=True)
    kept = sorted(ident.kept)

    def state(g: int, after: bool) -> GroupState:
        members = group_cands[g]
        label = {k: c.label for k, c in zip(index.values(), flat)}
        k = goal_of.index(g) if g in goal_of else None
        s = (seps if after else seps_before)[k] if k is not None else 0.0
        by = told.get(k, ()) if after else (("the data",) if s >= SEPARATED else ())
        return GroupState(members[0].label, tuple(c.label for c in members[1:]), float(s),
                          bool((k is None or s >= SEPARATED) and not would[g]), by if k is not None else (),
                          would[g], tuple(label[m] for m in alike[g]))

    groups_before = tuple(state(g, False) for g in range(len(group_cands)))
    groups_after = tuple(state(g, True) for g in range(len(group_cands)))
    goals_met = score[0] >= n_goals and not any(would)
    short = any(would) or (score[0] < n_goals and len(chosen) < max_tests)
    return Plan(
        planned.name, tuple(m.path for m in data), tuple(chosen), target, all_free,
        {symbols[k]: float(ident.std[k]) for k in kept}, {symbols[k]: float(effect[k]) for k in kept},
        {symbols[k]: _why(full, k, symbols) for k in structural},
        tuple(s for s in unidentified), tuple(s for s in unidentified if s not in symbols
                                              or symbols.index(s) not in ident.kept),
        groups_before, groups_after, goals_met, len(tests), planned, short)


def separating_tests(diagnosis, seed: int = 0, candidates: dict[str, Candidate] | None = None) -> dict[str, str]:
    """For each group of ``diagnosis`` (a :class:`~machinedsl.identify.diagnose.Diagnosis`) with members, the standard
    tests (at most three, the fewest that do it together: :func:`_best_option`) that tell its first candidate from
    the members the catalogue can tell it from, by the name of the group's candidate; groups no test tells apart
    are left out. ``candidates``: the candidates by label (default: those the diagnosis lists)."""
    fit = diagnosis.fit
    machine, data = fit.machine, list(fit.problem.parts)
    # a sensor's effect: the catalogue's tests, at a constant temperature, tell it from nothing
    groups = [s for s in diagnosis.missing if s.group and s.candidate.sensor is None]
    if not groups:
        return {}
    by_label = candidates if candidates is not None else {s.candidate.label: s.candidate for s in diagnosis.candidates}
    group_cands = [[s.candidate] + [by_label[m] for m in s.group if m in by_label
                                    and by_label[m].sensor is None] for s in groups]
    flat = list(dict.fromkeys(c for g in group_cands for c in g))
    index = {c.label: k for k, c in enumerate(flat)}
    first_order = fit.problem.first_order
    tests = catalogue(machine, None, seed, first_order.context.exact)
    sigma = diagnosis.noise if np.isfinite(diagnosis.noise) and diagnosis.noise > 0 else 1.0
    info = information(machine, data + [t.measurements(machine) for t in tests],
                       [float(sigma)] * len(data) + [t.sigma for t in tests], flat, first_order)
    nd = len(data)
    base = combine(list(info.factor[:nd]))
    raw = info.raw[:nd].sum(0)
    everything = combine(list(info.factor))
    n_values = fit.problem.obs.n
    out = {}
    for s, g in zip(groups, group_cands):
        energy = s.effect_rms ** 2 * n_values / float(sigma) ** 2
        idx = [index[c.label] for c in g]
        near = tuple([idx[0]] + [m for m in idx[1:]
                                 if pair_separation(everything, base, info, [idx[0], m], energy) >= SEPARATED])
        if len(near) < 2:
            continue
        goals = _Goals((), False, (near,), (energy,), base)
        factor, r, used, names = base, raw, set(), []
        score = _state(info, factor, r, goals, 1.0)[0]
        while len(names) < 3 and score[0] < 1:
            option = _best_option(info, nd, factor, r, goals, 1.0, tests, used, 3 - len(names), score)
            if option is None:
                break
            picked, trial = option
            used.update(picked)
            factor = combine([factor] + [info.factor[nd + t] for t in picked])
            r = r + sum(info.raw[nd + t] for t in picked)
            names += [tests[t].name for t in picked]
            score = trial[0]
        if score[0] >= 1:
            out[g[0].label] = " + ".join(names)
    return out
