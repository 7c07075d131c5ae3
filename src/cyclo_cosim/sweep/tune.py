"""Black-box tuning of a scenario's parameters: Optuna asks, sweep runs on Dask answer.

A tuning is a sequence of **batches**: the sampler is asked for ``batch`` trials (a point each
in the ``--param`` box), the points run as one explicit-point sweep per training scenario
(``driver.Sweep`` + ``run_sweep``, on the same runner and cluster as ``cyclo-cosim sweep``), and
the trials are told their scores in trial-number order. The optimiser is Optuna: TPE (the
default; bounded, log-scaled and integer parameters, constraints handled by ranking infeasible
trials below feasible ones) or CMA-ES (``sampler="cmaes"``, the ``cmaes`` package; better on
smooth continuous spaces of a few dimensions).

What makes it resumable and deterministic:

- the study lives in an Optuna ``JournalStorage`` (``DIR/journal.log``, append-only): every
  ask and tell is on disk when it happens, so after Ctrl-C or a crash the same command
  continues where it stopped;
- batch k is always trials ``[k*batch, (k+1)*batch)`` (the last one cut at the budget), all
  asked before any is told (TPE's constant liar sees the batch-mates as running), told in
  trial-number order; a batch interrupted between ask and tell is completed and evaluated
  again on resume (its points are in the journal);
- the sampler is made afresh before each ask, seeded with ``(seed, trial number)``, so a
  trial's point depends only on the seed and the trials before it in the journal, never on
  how many asks this process has made. Hence a given seed and batch size (``2 x workers`` by
  default) give the same trials, and an interrupted tuning resumed gives the trials of an
  uninterrupted one (also when the budget is raised, if the old budget is a multiple of the
  batch size).

Scores. The objective is a weighted sum of terms (``parse_terms``), averaged over the
training scenarios; a constraint is ``TERMS <= BOUND`` or ``>=``, its violation the worst over
the training scenarios. A run that is not ok (failed, crashed, timeout) makes its trial
**failed**: infeasible and never the best. TPE is told +inf for a failed trial, and every
trial's constraint values (``Trial.set_constraint``: "failed" = ``FAILED_VIOLATION`` or 0, and
each constraint's violation), so it ranks infeasible trials below feasible ones. CMA-ES has no
constraints in Optuna but uses only the ranking of the values: an infeasible trial is told
``PENALTY + violation``, a failed one ``FAILED_VALUE``. Nothing here
knows the cyclocopter.

Output directory::

    DIR/tune.json        the tuning's specification (a resume with another one is refused)
    DIR/journal.log      the Optuna journal (JournalFileBackend)
    DIR/trials.csv, trials.parquet   one row per trial: number, status, objective, feasible,
                         violation, parameters, per scenario its objective, constraint values,
                         the metrics the terms use, status and reason
    DIR/best.toml        the best feasible trial's parameters as [inst] tables of var = value
    DIR/convergence.png  objective per trial and the best so far
    DIR/validation.csv, validation.md  the scenario's own values and the best trial's on the
                         training and validation cases
    DIR/eval/, DIR/validation_runs/  the sweeps' own output directories
"""
from __future__ import annotations

import json
import math
import re
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import save_figure, write_atomic
from ..errors import CliError
from .metrics import STATS, parse_metrics
from .params import Param, once_each

FAILED_VIOLATION = 1e9  # a failed run's constraint violation as TPE sees it
PENALTY = 1e12          # CMA-ES: an infeasible trial's value is PENALTY + violation
FAILED_VALUE = 1e15     # CMA-ES: a failed trial's value
SAMPLERS = ("tpe", "cmaes")


# -- the search space ------------------------------------------------------------------------

@dataclass
class TuneParam:
    """``INST.VAR=LOW:HIGH`` (uniform), ``LOW:HIGH:log`` (log-uniform, LOW > 0) or
    ``LOW:HIGH:int`` (integers)."""
    target: str
    low: float
    high: float
    scale: str = "linear"  # linear | log | int

    def distribution(self):
        from optuna.distributions import FloatDistribution, IntDistribution
        if self.scale == "int":
            return IntDistribution(int(self.low), int(self.high))
        return FloatDistribution(self.low, self.high, log=self.scale == "log")

    def spec(self):
        return {"target": self.target, "low": self.low, "high": self.high, "scale": self.scale}


def parse_tune_param(text: str) -> TuneParam:
    what = f"--param {text}"
    target, eq, rng = (s.strip() for s in text.partition("="))
    inst, dot, var = target.partition(".")
    if not (eq and inst and dot and var):
        raise CliError(f"{what}: expected INST.VAR=LOW:HIGH[:log|:int]")
    parts = rng.split(":")
    if len(parts) not in (2, 3):
        raise CliError(f"{what}: expected LOW:HIGH, LOW:HIGH:log or LOW:HIGH:int")
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise CliError(f"{what}: LOW and HIGH must be numbers") from None
    scale = parts[2] if len(parts) == 3 else "linear"
    if scale not in ("log", "int", "linear"):
        raise CliError(f"{what}: scale '{scale}' is not log, int or linear")
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise CliError(f"{what}: need finite LOW < HIGH, got {low:g}:{high:g}")
    if scale == "log" and low <= 0:
        raise CliError(f"{what}: a log scale needs LOW > 0, got {low:g}")
    if scale == "int" and (low != int(low) or high != int(high)):
        raise CliError(f"{what}: an int scale needs integer LOW and HIGH")
    return TuneParam(target, low, high, scale)


def parse_tune_params(texts) -> list[TuneParam]:
    if not texts:
        raise CliError("no --param given (INST.VAR=LOW:HIGH[:log|:int])")
    return once_each([parse_tune_param(t) for t in texts])


# -- objective and constraints ---------------------------------------------------------------

@dataclass
class Term:
    """One weighted term: ``[WEIGHT*]QUANTITY``. QUANTITY is ``rmse:A:B`` (the sweep metric),
    ``STAT:SIGNAL`` (STAT one of final, min, max, mean, rms), ``max_abs:SIGNAL``
    (max(|min|, |max|)) or the name of a summary column (e.g. a key of a ``call:`` metric)."""
    weight: float
    quantity: str

    def columns(self) -> list[str]:
        q = self.quantity
        if q.startswith("rmse:"):
            _, a, b = q.split(":")
            return [f"rmse({a},{b})"]
        kind, _, sig = q.partition(":")
        if kind == "max_abs":
            return [f"{sig}.min", f"{sig}.max"]
        if kind in STATS and sig:
            return [f"{sig}.{kind}"]
        return [q]

    def metrics(self) -> tuple[list, list]:
        """(sweep metric specs, statistic signals) this term needs computed."""
        q = self.quantity
        if q.startswith("rmse:"):
            return [q], []
        kind, _, sig = q.partition(":")
        if kind == "max_abs":
            return ["min", "max"], [sig]
        if kind in STATS and sig:
            return [kind], [sig]
        return [], []

    def value(self, row: dict) -> float:
        cols = self.columns()
        v = [row.get(c, math.nan) for c in cols]
        if len(cols) == 2:
            return self.weight * max(abs(v[0]), abs(v[1]))
        return self.weight * v[0]

    def text(self):
        return self.quantity if self.weight == 1.0 else f"{self.weight:g}*{self.quantity}"


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_SPLIT = re.compile(r"(?<![eE])\+")


def parse_terms(text: str, what: str) -> list[Term]:
    """``TERM + TERM + ...``, each ``[WEIGHT*]QUANTITY`` (see ``Term``)."""
    terms = []
    for raw in _SPLIT.split(text):
        raw = raw.strip()
        if not raw:
            raise CliError(f"{what} '{text}': empty term (expected W*QUANTITY + W*QUANTITY ...)")
        m = re.fullmatch(rf"({_NUM})\s*\*\s*(.+)", raw)
        weight, q = (float(m.group(1)), m.group(2).strip()) if m else (1.0, raw)
        if not q or any(c.isspace() for c in q) or "*" in q:
            raise CliError(f"{what} '{text}': term '{raw}' is not [WEIGHT*]QUANTITY")
        if q.startswith("rmse:"):
            parts = q.split(":")
            if len(parts) != 3 or not parts[1] or not parts[2]:
                raise CliError(f"{what} '{text}': '{q}' is not rmse:SIGNAL:REFERENCE")
        kind, colon, sig = q.partition(":")
        if colon and not q.startswith("rmse:") and (kind not in STATS + ("max_abs",) or not sig):
            raise CliError(f"{what} '{text}': '{q}' is not STAT:SIGNAL with STAT one of "
                           f"{', '.join(STATS + ('max_abs',))} (nor rmse:A:B nor a column name)")
        terms.append(Term(weight, q))
    return terms


@dataclass
class Constraint:
    terms: list
    op: str  # "<=" | ">="
    bound: float
    text: str

    def violation(self, row) -> float:
        """> 0: violated by that much; <= 0: satisfied."""
        v = sum(t.value(row) for t in self.terms)
        return v - self.bound if self.op == "<=" else self.bound - v


def parse_constraint(text: str) -> Constraint:
    m = re.fullmatch(r"(.+?)\s*(<=|>=)\s*(" + _NUM + r")\s*", text)
    if not m:
        raise CliError(f"--constraint '{text}': expected TERMS <= NUMBER or TERMS >= NUMBER")
    return Constraint(parse_terms(m.group(1), "--constraint"), m.group(2), float(m.group(3)),
                      text.strip())


def needed_metrics(terms: list) -> tuple[list, list]:
    specs, signals = [], []
    for t in terms:
        s, g = t.metrics()
        specs += [x for x in s if x not in specs]
        signals += [x for x in g if x not in signals]
    return specs, signals


# -- the tuning ------------------------------------------------------------------------------

@dataclass
class Case:
    """A scenario evaluated with extra fixed overrides (a training or validation case)."""
    scenario: Path
    sets: list = field(default_factory=list)
    tag: str = ""


@dataclass
class Tuning:
    scenarios: list            # training scenarios (Paths)
    params: list               # TuneParam
    objective: list            # Term
    constraints: list = field(default_factory=list)
    budget: int = 100
    seed: int = 0
    batch: int | None = None   # default: 2 x workers
    sampler: str = "tpe"
    metrics: list = field(default_factory=list)  # extra sweep metrics (call: hooks)
    sets: list = field(default_factory=list)
    swaps: list = field(default_factory=list)
    start: float | None = None
    stop: float | None = None
    step: float | None = None
    timeout: float | None = 600.0
    validate: list = field(default_factory=list)  # Case
    start_at_defaults: bool = True  # trial 0 = the scenario's own values

    def training(self) -> list[Case]:
        return _tagged([Case(Path(s).resolve(), []) for s in self.scenarios])

    def sweep_metrics(self):
        specs, signals = needed_metrics(self.objective + [t for c in self.constraints
                                                          for t in c.terms])
        return parse_metrics(list(self.metrics) + specs), signals or None

    def spec(self, batch):
        return {"scenarios": [str(Path(s).resolve()) for s in self.scenarios],
                "params": [p.spec() for p in self.params],
                "objective": " + ".join(t.text() for t in self.objective),
                "constraints": [c.text for c in self.constraints], "seed": self.seed,
                "batch": batch, "sampler": self.sampler, "metrics": list(self.metrics),
                "sets": list(self.sets), "swaps": list(self.swaps), "start": self.start,
                "stop": self.stop, "step": self.step,
                "start_at_defaults": self.start_at_defaults}


def _tagged(cases):
    seen = {}
    for c in cases:
        base = c.tag or c.scenario.stem + ("".join(f"[{s}]" for s in c.sets) if c.sets else "")
        base = re.sub(r"[^\w.\-\[\]=]", "_", base)
        n = seen.get(base, 0)
        seen[base] = n + 1
        c.tag = base if n == 0 else f"{base}_{n}"
    return cases


def default_values(case: Case, t: Tuning) -> dict:
    """The values the scenario itself gives the tuned parameters (its instance parameters,
    else the FMU's start values), with the tuning's fixed overrides applied."""
    from fmpy import read_model_description

    from ..scenario import loader as S
    sc = S.load(case.scenario, sets=list(t.sets) + list(case.sets), swaps=t.swaps,
                build=False)
    by = {i.name: i for i in sc.system.instances}
    out = {}
    for p in t.params:
        inst, _, var = p.target.partition(".")
        if inst not in by:
            raise CliError(f"--param {p.target}: {case.scenario} has no instance '{inst}'")
        spec = by[inst]
        if var in spec.values:
            out[p.target] = float(spec.values[var])
            continue
        fmu_name = {v: k for k, v in (spec.map or {}).items()}.get(var, var)
        md = read_model_description(str(spec.fmu), validate=False)
        hit = [v for v in md.modelVariables if v.name == fmu_name]
        if not hit or hit[0].start is None:
            raise CliError(f"--param {p.target}: {spec.fmu} has no variable '{fmu_name}' with "
                           "a start value")
        out[p.target] = float(hit[0].start)
    return out


def _trial_seed(seed: int, number: int) -> int:
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def make_sampler(name: str, seed: int, n_startup: int):
    import optuna
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if name == "tpe":
            return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                              n_startup_trials=n_startup)
        if name == "cmaes":
            try:
                import cmaes  # noqa: F401
            except ImportError:
                raise CliError("--sampler cmaes needs the package 'cmaes' (pip install cmaes)")\
                    from None
            return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=0,
                                                warn_independent_sampling=False)
    raise CliError(f"--sampler {name}: unknown (known: {', '.join(SAMPLERS)})")


def _score(t: Tuning, rows: list[dict]) -> dict:
    """The trial's record from its run in each training case (``rows``: summary rows)."""
    per, viol, failed, reasons = {}, [-math.inf] * len(t.constraints), False, []
    for c, row in zip(t.training(), rows):
        rec = {"status": row["status"], "reason": row.get("reason") or ""}
        cols = [col for term in t.objective + [x for k in t.constraints for x in k.terms]
                for col in term.columns()]
        rec.update({col: _f(row.get(col)) for col in cols})
        obj = math.nan
        if row["status"] == "ok":
            obj = sum(term.value(row) for term in t.objective)
            if not math.isfinite(obj):
                rec["status"] = "failed"
                rec["reason"] = f"objective is {obj} ({', '.join(cols)})"
        if rec["status"] == "ok":
            for j, k in enumerate(t.constraints):
                v = k.violation(row)
                rec[f"c{j}"] = v
                if not math.isfinite(v):
                    rec["status"], rec["reason"] = "failed", f"constraint '{k.text}' is {v}"
                else:
                    viol[j] = max(viol[j], v)
        rec["objective"] = obj
        if rec["status"] != "ok":
            failed = True
            reasons.append(f"{c.tag}: {rec['status']}: {rec['reason']}")
        per[c.tag] = rec
    objective = math.nan if failed else float(np.mean([r["objective"] for r in per.values()]))
    worst = max(viol) if viol else 0.0
    status = "failed" if failed else ("infeasible" if worst > 0 else "ok")
    # what the sampler sees: [run failed, constraint 0, 1, ...], > 0 = violated
    constraints = [FAILED_VIOLATION if failed else 0.0] + [
        0.0 if failed else max(0.0, v) for v in viol]
    return {"status": status, "objective": objective, "violation": math.nan if failed
            else worst, "constraints": constraints, "per_case": per,
            "reason": "; ".join(reasons)}


def _f(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


class _Evaluator:
    """Runs points as explicit-point sweeps, one per case, on one Dask client."""

    def __init__(self, t: Tuning, client, out: Path):
        self.t, self.client, self.out = t, client, out
        self.metrics, self.signals = t.sweep_metrics()
        self.seconds = 0.0

    def run(self, case: Case, pts: list[dict], where: Path) -> list[dict]:
        import pandas as pd

        from .driver import Sweep, run_sweep
        sw = Sweep(case.scenario, [Param(p.target) for p in self.t.params], points=pts,
                   sets=list(self.t.sets) + list(case.sets), swaps=list(self.t.swaps),
                   start=self.t.start, stop=self.t.stop, step=self.t.step,
                   timeout=self.t.timeout, metrics=self.metrics,
                   metric_signals=self.signals, keep_csv=False)
        t0 = time.perf_counter()
        df = run_sweep(sw, where, client=self.client, progress=False)
        self.seconds += time.perf_counter() - t0
        rows = df.to_dict("records")
        known = set(df.columns)
        for term in self.t.objective + [x for k in self.t.constraints for x in k.terms]:
            missing = [c for c in term.columns() if c not in known]
            ok = any(r["status"] == "ok" for r in rows)
            if missing and ok:  # an ok run has every metric column: the name is wrong
                metric_cols = [c for c in df.columns if c not in (
                    "run", "status", "reason", "wall_time_s", "task_time_s", "sim_time_s",
                    "sim_call_s", "sim_cpu_s", "cpu_time_s", "returncode", "skipped", "csv")
                    and c not in {p.target for p in self.t.params}]
                raise CliError(f"term '{term.text()}': {case.scenario.name} runs report no "
                               f"column {', '.join(missing)} (metric columns: "
                               f"{', '.join(metric_cols) or 'none'}; a call: metric's keys "
                               "need --metric call:module:function)")
        return rows

    def score(self, pts: list[dict], where: Path) -> list[dict]:
        per_case = [self.run(c, pts, where / c.tag) for c in self.t.training()]
        return [_score(self.t, [rows[i] for rows in per_case]) for i in range(len(pts))]


def _open_study(t: Tuning, out: Path, batch: int):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    spec = t.spec(batch)
    spec_path = out / "tune.json"
    if spec_path.exists():
        old = json.loads(spec_path.read_text()).get("spec")
        if old != spec:
            diff = sorted(k for k in spec if old is None or old.get(k) != spec.get(k))
            raise CliError(f"{out}: holds another tuning (differs in {', '.join(diff)}); "
                           "use another -o DIR or remove it")
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(out / "journal.log")))
    study = optuna.create_study(study_name="tune", storage=storage, direction="minimize",
                                load_if_exists=True)
    return study, spec


def tune(t: Tuning, out_dir, scheduler=None, workers=2, progress=True, client=None,
         _after_evaluate=None, dashboard=None) -> dict:
    """Run (or resume) the tuning into ``out_dir``; returns a summary dict (best trial,
    its parameters, counts, files). ``_after_evaluate(batch_index)``: test hook called between
    a batch's evaluation and its tell (raising there is an interruption). ``dashboard``: the
    local cluster's Dask dashboard address (None: none), as for ``run_sweep``."""
    import optuna
    from optuna.trial import TrialState

    from .cluster import make_client
    from .driver import _stop_runners

    if t.budget < 1:
        raise CliError(f"--budget must be >= 1, got {t.budget}")
    if t.sampler not in SAMPLERS:
        raise CliError(f"--sampler {t.sampler}: unknown (known: {', '.join(SAMPLERS)})")
    if not t.scenarios:
        raise CliError("no training scenario given")
    for s in list(t.scenarios) + [c.scenario for c in t.validate]:
        if not Path(s).is_file():
            raise CliError(f"{s}: scenario file not found")
    batch = t.batch or 2 * workers
    if batch < 1:
        raise CliError(f"--batch must be >= 1, got {batch}")
    out = Path(out_dir).resolve()
    dists = {p.target: p.distribution() for p in t.params}
    defaults = None
    if t.start_at_defaults:
        defaults = default_values(t.training()[0], t)
        for p in t.params:
            v = defaults[p.target]
            if not (p.low <= v <= p.high):
                raise CliError(f"--param {p.target}={p.low:g}:{p.high:g}: the scenario's own "
                               f"value {v:g} is outside the range (widen it, or "
                               "--no-start-at-defaults)")
    t_check = time.perf_counter()
    _check_cases(t)  # every scenario loads with every parameter at both ends of its range
    check_s = time.perf_counter() - t_check
    own = client is None
    cluster = None
    if own:  # connect before writing anything: an unreachable scheduler leaves no output
        client, cluster = make_client(scheduler, workers, dashboard)
        if dashboard is not None or scheduler:
            print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
    ev = _Evaluator(t, client, out)
    t0 = time.perf_counter()
    n_startup = min(10, max(2, t.budget // 10))
    try:
        _probe(t, ev, defaults)  # a term naming no metric column fails before any output
        study, spec = _open_study(t, out, batch)
        if defaults is not None and not study.get_trials(deepcopy=False):
            study.enqueue_trial({k: (int(v) if isinstance(dists[k], optuna.distributions.
                                                          IntDistribution) else v)
                                 for k, v in defaults.items()})
        write_atomic(out / "tune.json", json.dumps({"spec": spec}, indent=1) + "\n")
        k = 0
        while k * batch < t.budget:
            lo, hi = k * batch, min((k + 1) * batch, t.budget)
            trials = {tr.number: tr for tr in study.get_trials(deepcopy=False)}
            if all(n in trials and trials[n].state.is_finished() for n in range(lo, hi)):
                k += 1
                continue
            for n in range(lo, hi):  # complete the batch's asks (a resume may find some)
                if n in trials and trials[n].state != TrialState.WAITING:
                    continue
                study.sampler = make_sampler(t.sampler, _trial_seed(t.seed, n), n_startup)
                tr = study.ask(dists)
                if tr.number != n:
                    raise CliError(f"{out / 'journal.log'}: asked trial {tr.number}, expected "
                                   f"{n} (the journal was changed by another process?)")
            trials = {tr.number: tr for tr in study.get_trials(deepcopy=False)}
            todo = [n for n in range(lo, hi) if trials[n].state == TrialState.RUNNING]
            pts = [dict(trials[n].params) for n in todo]
            scores = ev.score([{k_: float(v) for k_, v in p.items()} for p in pts],
                              out / "eval") if todo else []
            if _after_evaluate is not None:
                _after_evaluate(k)
            for n, sc in zip(todo, scores):  # in trial-number order
                for key in ("status", "objective", "violation", "per_case", "reason",
                            "constraints"):
                    study._storage.set_trial_user_attr(trials[n]._trial_id, key, sc[key])
                trial = optuna.trial.Trial(study, trials[n]._trial_id)
                for j, v in enumerate(sc["constraints"]):  # TPE ranks infeasible ones last
                    trial.set_constraint("failed" if j == 0 else f"c{j - 1}", v)
                study.tell(n, _told_value(t.sampler, sc))
            if progress:
                _progress(study, hi, t.budget, time.perf_counter() - t0)
            k += 1
        rows = trial_rows(study, t)
        best = best_row(rows)
        write_trials(rows, t, out)
        plot_convergence(rows, out / "convergence.png")
        if best is not None:
            write_atomic(out / "best.toml", params_toml(
                {p.target: best[p.target] for p in t.params},
                f"best of {len(rows)} trials: trial {best['number']}, objective "
                f"{best['objective']!r} ({spec['objective']})"))
        else:
            (out / "best.toml").unlink(missing_ok=True)
        validation = None
        if best is not None:
            validation = validate(t, ev, defaults, {p.target: float(best[p.target])
                                                    for p in t.params}, out)
        summary = {"spec": spec, "trials": len(rows),
                   "counts": {s: sum(r["status"] == s for r in rows)
                              for s in ("ok", "infeasible", "failed")},
                   "best": None if best is None else {
                       "number": int(best["number"]), "objective": best["objective"],
                       "params": {p.target: best[p.target] for p in t.params}},
                   "defaults": defaults, "elapsed_s": time.perf_counter() - t0,
                   "evaluation_s": ev.seconds, "check_s": check_s}
        write_atomic(out / "tune.json", json.dumps(summary, indent=1, default=float) + "\n")
        summary["validation"] = validation
        return summary
    finally:
        if own:
            _stop_runners(client)
            client.close()
            if cluster is not None:
                cluster.close()


def _probe(t: Tuning, ev: _Evaluator, defaults):
    """One run (the scenario's own values, else the middle of the box) on each training
    scenario, in a temporary directory: ``_Evaluator.run`` checks that every term's columns
    exist, so a misspelt metric is an error before the journal is started."""
    import tempfile
    pt = defaults or {p.target: (p.low + p.high) / 2 if p.scale != "log"
                      else math.sqrt(p.low * p.high) for p in t.params}
    with tempfile.TemporaryDirectory(prefix="cyclo-tune-probe-") as tmp:
        for c in t.training():
            rows = ev.run(c, [pt], Path(tmp) / c.tag)
            if rows[0]["status"] == "ok":
                return
    # no probe run was ok: the columns are checked with the first ok run of the tuning


def _check_cases(t: Tuning):
    """Load every training and validation case with the parameters at both ends (bad instance,
    variable or value: a CliError naming it, before anything runs)."""
    from ..scenario import loader as S
    for c in t.training() + list(t.validate):
        for end in ("low", "high"):
            sets = [f"{p.target}={getattr(p, end)!r}" for p in t.params]
            S.load(c.scenario, sets=list(t.sets) + list(c.sets) + sets, swaps=t.swaps,
                   start=t.start, stop=t.stop, step=t.step)


def _told_value(sampler, sc):
    if sampler == "tpe":
        return math.inf if sc["status"] == "failed" else sc["objective"]
    if sc["status"] == "failed":
        return FAILED_VALUE
    return sc["objective"] if sc["status"] == "ok" else PENALTY + sc["violation"]


def _progress(study, n, budget, elapsed):
    rows = [tr for tr in study.get_trials(deepcopy=False) if tr.state.is_finished()]
    ok = [tr for tr in rows if tr.user_attrs.get("status") == "ok"]
    bad = len(rows) - len(ok)
    best = min(ok, key=lambda tr: (tr.user_attrs["objective"], tr.number)) if ok else None
    text = f"tune: trial {n} of {budget}, " + (
        f"best {best.user_attrs['objective']:.6g} (trial {best.number})" if best
        else "no feasible trial yet") + (f", {bad} infeasible or failed" if bad else "") \
        + f", {elapsed:.0f} s"
    print(text, file=sys.stderr, flush=True)


# -- output ----------------------------------------------------------------------------------

def trial_rows(study, t: Tuning) -> list[dict]:
    """One dict per finished trial, in trial-number order (the journal's own data only:
    deterministic, no wall times)."""
    rows = []
    for tr in sorted(study.get_trials(deepcopy=False), key=lambda x: x.number):
        if not tr.state.is_finished():
            continue
        ua = tr.user_attrs
        row = {"number": tr.number, "status": ua.get("status", tr.state.name.lower()),
               "objective": _f(ua.get("objective")),
               "feasible": ua.get("status") == "ok", "violation": _f(ua.get("violation"))}
        row.update({p.target: float(tr.params[p.target]) for p in t.params})
        for tag, rec in (ua.get("per_case") or {}).items():
            for key, v in rec.items():
                row[f"{tag}:{key}"] = v
        row["reason"] = ua.get("reason", "")
        rows.append(row)
    return rows


def best_row(rows):
    ok = [r for r in rows if r["feasible"] and math.isfinite(r["objective"])]
    return min(ok, key=lambda r: (r["objective"], r["number"])) if ok else None


def write_trials(rows, t, out: Path):
    import pandas as pd

    from ..atomic import atomic_path
    df = pd.DataFrame(rows)
    write_atomic(out / "trials.csv", df.to_csv(index=False))
    with atomic_path(out / "trials.parquet") as tmp:
        df.to_parquet(tmp, index=False)


def params_toml(values: dict, comment: str = "") -> str:
    """``[inst]`` tables of ``var = value`` (floats as repr: the value read back is the same
    double)."""
    by = {}
    for target, v in values.items():
        inst, _, var = target.partition(".")
        by.setdefault(inst, []).append((var, v))
    lines = [f"# {comment}"] if comment else []
    for inst, items in by.items():
        lines += ["", f"[{_key(inst)}]"]
        for var, v in items:
            lines.append(f"{_key(var)} = {_toml_number(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(name):
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _toml_number(v):
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


def plot_convergence(rows, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.5))
    n = np.array([r["number"] for r in rows])
    obj = np.array([r["objective"] if r["feasible"] else np.nan for r in rows], float)
    ax.plot(n, obj, ".", color="0.5", label="feasible trial")
    bad = [r["number"] for r in rows if not r["feasible"]]
    best = np.fmin.accumulate(np.where(np.isnan(obj), np.inf, obj)) if len(obj) else obj
    ax.step(n, np.where(np.isinf(best), np.nan, best), where="post", color="C0",
            label="best so far")
    if bad:
        lo = np.nanmin(obj) if np.isfinite(obj).any() else 0.0
        ax.plot(bad, [lo] * len(bad), "x", color="C3", label="infeasible or failed")
    if np.isfinite(obj).any() and np.nanmin(obj) > 0 and np.nanmax(obj) / np.nanmin(obj) > 20:
        ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def validate(t: Tuning, ev: _Evaluator, defaults, best: dict, out: Path) -> list[dict]:
    """The objective (and feasibility) of the scenario's own values and of the best trial on
    every training and validation case: validation.csv / validation.md."""
    import pandas as pd

    from ..results import markdown as md
    cases = [("training", c) for c in t.training()] + \
        [("validation", c) for c in _tagged(list(t.validate))]
    pts = ([defaults] if defaults is not None else []) + [best]
    rows = []
    for role, c in cases:
        sub = Tuning(**{**t.__dict__, "scenarios": [c.scenario]})  # scored alone
        recs = ev.run(c, pts, out / "validation_runs" / f"{role}_{c.tag}")
        scored = [_score(sub, [r]) for r in recs]
        row = {"set": role, "case": c.tag, "scenario": str(c.scenario),
               "sets": " ".join(c.sets)}
        names = (["default"] if defaults is not None else []) + ["tuned"]
        for name, s in zip(names, scored):
            row[f"{name} objective"] = s["objective"]
            row[f"{name} status"] = s["status"]
            row[f"{name} violation"] = s["violation"]  # < 0: the margin
            for key, v in next(iter(s["per_case"].values())).items():
                if key not in ("status", "reason", "objective"):
                    row[f"{name} {key}"] = v  # the metric columns the terms use
        rows.append(row)
    df = pd.DataFrame(rows)
    write_atomic(out / "validation.csv", df.to_csv(index=False))
    fmt = (lambda v: f"{v:.6g}" if isinstance(v, float) else md.escape(str(v)))
    write_atomic(out / "validation.md", md.table(list(df.columns),
                                                 ([fmt(v) for v in r] for r in
                                                  df.itertuples(index=False))) + "\n")
    return rows
