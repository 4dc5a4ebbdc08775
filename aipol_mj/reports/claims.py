"""The paper's claims (Sec. 4) set beside what an experiment's table measured, with a verdict.

Verdicts (`VERDICTS`): ``reproduced`` (the measurement agrees with the claim), ``partly`` (it
agrees in some runs or cells only), ``not reproduced``, ``qualitative`` (the paper states it in
words or pictures, and a proxy measured here agrees in direction; units that differ from the
paper's make it a comparison of shapes; only for a claim the paper makes in words or pictures
and measured through such a proxy), ``not tested`` (the claim lies outside the grid run: no
run could test it), and ``not measured`` (no finished runs). ``reproduced`` needs the whole
range a claim names: a claim that holds on part of its range is ``partly``.

The claims this package makes of its own (its defaults, its controls), which the paper does
not, are marked ``beyond`` and reported in a table of their own, "beyond the paper".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

from aipol_mj import experiments as ex
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.recipes import TABLE_1
from aipol_mj.reports.figures import BICYCLE_NAMES, format_number

Rows = Sequence[Mapping[str, Any]]


REPRODUCED, PARTLY, NOT_REPRODUCED, QUALITATIVE, NOT_TESTED, NOT_MEASURED = (
    "reproduced", "partly", "not reproduced", "qualitative", "not tested", "not measured"
)
VERDICTS = (REPRODUCED, PARTLY, NOT_REPRODUCED, QUALITATIVE, NOT_TESTED, NOT_MEASURED)
#: The "paper" column of a claim the paper does not make (a `Claim` with ``beyond``).
NOT_IN_PAPER = "(not in the paper)"
#: What each verdict means, for the legend of the reports.
VERDICT_MEANINGS = {
    REPRODUCED: "the measurement agrees with the claim",
    PARTLY: "it agrees in some runs or grid cells, or on part of the claimed range, only",
    NOT_REPRODUCED: "it does not agree",
    QUALITATIVE: "the paper shows it in words or pictures; a proxy measured here agrees",
    NOT_TESTED: "the claim lies outside the grid that was run",
    NOT_MEASURED: "no finished runs",
}


class Claim(NamedTuple):
    """One row of the report: a claim of the paper, its value there, ours, and the verdict."""

    experiment: str
    claim: str
    paper: str
    measured: str
    verdict: str = NOT_MEASURED
    #: A claim of this package's own (its defaults, a control), not the paper's.
    beyond: bool = False


def _share(hits: int, total: int) -> str:
    """The verdict of a claim that holds in ``hits`` of ``total`` runs (or cells)."""
    if total == 0:
        return NOT_MEASURED
    return REPRODUCED if hits == total else PARTLY if hits else NOT_REPRODUCED


def runs_text(count: int, total: int | None = None) -> str:
    """'1 run', '3 of 5 runs'."""
    if total is None:
        return f"{count} run" + ("" if count == 1 else "s")
    return f"{count} of {total} run" + ("" if total == 1 else "s")


def claims_of(name: str, rows: Rows) -> list[Claim]:
    """The claims of experiment ``name``, measured on its table ``rows``."""
    return {
        ex.FRICTION: _friction,
        ex.BICYCLE: _bicycle,
        ex.MAPS: _maps,
        ex.PENDULUM: _pendulum,
    }[name](rows)


def _count(row: Mapping[str, Any] | None) -> str:
    if row is None or not row["runs"]:
        return "no finished runs"
    return runs_text(row["successes"], row["runs"])


# Fig. 1 ---------------------------------------------------------------------------------------

_METHOD_NAMES = {
    "model_based": "AIPoL (known model)",
    "model_free": "AIPoL (model-free)",
    "sarsa": "SARSA(lambda)",
}


def _steps(row: Mapping[str, Any] | None) -> str:
    if row is None or row["steps_mean"] is None:
        return "no finished runs"
    return (
        f"{_count(row)} reach the goal, in {row['steps_mean']:.0f} ± {row['steps_std']:.0f} "
        "steps"
    )


def _friction(rows: Rows) -> list[Claim]:
    name = ex.FRICTION
    by = {(r["friction"], r["method"]): r for r in rows}
    frictions = sorted({r["friction"] for r in rows})
    if not frictions:
        return [Claim(name, "steps to the goal vs friction (Fig. 1)", "-", "no finished runs")]
    closest = min(frictions, key=lambda f: abs(f - 0.01))
    aipol = [by[closest, m] for m in ("model_based", "model_free") if (closest, m) in by]
    return [
        Claim(
            name,
            f"friction {closest:g}, 1 CD of 1,000 states: both AIPoL variants reach the goal",
            "'excellent' for the known and the unknown model (Sec. 4.2)",
            "; ".join(
                f"{_METHOD_NAMES[method]}: {_steps(by.get((closest, method)))}"
                for method in ex.METHODS
                if (closest, method) in by
            ),
            _share(sum(r["successes"] for r in aipol), sum(r["runs"] for r in aipol)),
        ),
        _friction_compare(
            by, frictions, 0.01, 0.02,
            "moderate friction ].01, .02]: AIPoL outperforms SARSA",
            "significantly better (Fig. 1)", "aipol",
        ),
        _friction_compare(
            by, frictions, 0.0, 0.005,
            "low friction: SARSA outperforms AIPoL (quasi-reversible dynamics)",
            "AIPoL dominated by SARSA (Fig. 1)", "sarsa",
        ),
        _friction_above(by, frictions),
    ]


def _friction_compare(by: Mapping[tuple, Mapping[str, Any]], frictions: list[float],
                      low: float, high: float, label: str, paper: str, winner: str) -> Claim:
    """``winner`` ('aipol' or 'sarsa') needs fewer mean steps in ]low, high]."""
    name = ex.FRICTION
    chosen = [f for f in frictions if low < f <= high or (low == 0 and f == 0)]
    if not chosen:
        return Claim(name, label, paper, f"the grid has no friction in ]{low:g}, {high:g}]",
                     NOT_TESTED)
    pairs = [
        (f, by[f, "model_based"], by[f, "sarsa"])
        for f in chosen
        if (f, "model_based") in by
        and (f, "sarsa") in by
        and by[f, "model_based"]["steps_mean"] is not None
        and by[f, "sarsa"]["steps_mean"] is not None
    ]
    if not pairs:
        return Claim(name, label, paper, "no finished runs of both methods")
    both_fail = [f for f, a, s in pairs if not a["successes"] and not s["successes"]]
    decided = [(f, a, s) for f, a, s in pairs if f not in both_fail]
    better = {
        "aipol": [(f, a, s) for f, a, s in decided if a["steps_mean"] < s["steps_mean"]],
        "sarsa": [(f, a, s) for f, a, s in decided if s["steps_mean"] < a["steps_mean"]],
    }
    loser = "sarsa" if winner == "aipol" else "aipol"
    who = {"aipol": "AIPoL (known model)", "sarsa": "SARSA"}

    def listed(items) -> str:
        return "; ".join(
            f"at {f:g}, {a['steps_mean']:.0f} vs {s['steps_mean']:.0f}" for f, a, s in items
        )

    parts = [
        f"{who[winner]} needs fewer mean steps at {len(better[winner])} of the "
        f"{len(decided)} frictions where either reaches the goal"
        + (f" (AIPoL vs SARSA: {listed(better[winner])})" if better[winner] else "")
    ]
    if better[loser]:
        parts.append(f"{who[loser]} needs fewer {listed(better[loser])}")
    if both_fail:
        parts.append(
            "both miss the goal (1,000 steps, the cap) at "
            + ", ".join(f"{f:g}" for f in both_fail)
            + f": the claim holds at {len(better[winner])} of the {len(pairs)} frictions "
            "of its range"
        )
    # The claim is over its whole range: a friction where neither method reaches the
    # goal is one where it does not hold.
    return Claim(name, label, paper, "; ".join(parts), _share(len(better[winner]), len(pairs)))


def _friction_above(by: Mapping[tuple, Mapping[str, Any]], frictions: list[float]) -> Claim:
    """The claim that every method fails above .02: only frictions above .02 test it."""
    above = [f for f in frictions if f > 0.02]
    if not above:
        measured = f"the grid stops at friction {max(frictions):g}: no run above .02"
        verdict = NOT_TESTED
    else:
        done = [f for f in above if any(by.get((f, m)) and by[f, m]["runs"] for m in ex.METHODS)]
        fail = [
            f for f in done
            if not any(by.get((f, m)) and by[f, m]["successes"] for m in ex.METHODS)
        ]
        measured = (
            f"every method misses the goal at {len(fail)} of the {len(done)} frictions above "
            f".02 ({', '.join(f'{f:g}' for f in above)})"
        )
        verdict = _share(len(fail), len(done))
    return Claim(
        ex.FRICTION,
        "high friction: the engine cannot climb the hill, every method fails",
        "both fail above .02 (paper's dynamics)",
        measured,
        verdict,
    )


# Fig. 2 ---------------------------------------------------------------------------------------


_RECIPE_NAMES = {"paper": "Table 1", "default": "defaults"}
# The paper's two budgets, 20 x 5 and 1 x 5 states: "few, short" means at most 100 states.
_FEW_STATES = 100


def _bicycle(rows: Rows) -> list[Claim]:
    """The paper's two bicycle claims for each bicycle and recipe the table holds."""
    claims = []
    groups: dict[tuple, list] = {}
    for row in rows:
        groups.setdefault((row.get("model", "mujoco"), row.get("recipe", "paper")), []).append(row)
    default = AIPoLConfig.for_domain("bicycle")
    for (model, recipe), mine in groups.items():
        where = f" [{BICYCLE_NAMES.get(model, model)}, {_RECIPE_NAMES.get(recipe, recipe)}]"
        by = {(r["n_cds"], r["cd_length"], r["cd_start"]): r for r in mine}
        cells = [
            ((20, 5, "random"), "20 CDs of length 5 from random states balance the bicycle",
             "100 of 100 runs balance 30,000 steps"),
            ((1, 5, "target"), "1 CD of length 5 from the equilibrium suffices",
             "100 of 100 runs"),
        ]
        if recipe == "default":
            cells.append((
                (default.cd.n_cds, default.cd.length, default.cd.start),
                f"the defaults' {default.cd.n_cds} CDs of up to {default.cd.length} states "
                f"({default.cd.generator} rider, {default.cd.start} start) balance the bicycle",
                NOT_IN_PAPER,
            ))
        for cell, claim, paper in cells:
            row = by.get(cell)
            if row is not None:
                claims.append(Claim(
                    ex.BICYCLE, claim + where, paper,
                    f"{_count(row)} balance {row['steps']:,} steps",
                    _share(row["successes"], row["runs"]), beyond=paper == NOT_IN_PAPER,
                ))
        claims.append(_few_short_cds(mine, where))
    return claims


def _few_short_cds(mine: Rows, where: str) -> Claim:
    """Fig. 2's "few, short CDs are enough" on one bicycle and recipe's rows."""
    perfect = [r for r in mine if r["runs"] and r["successes"] == r["runs"]]
    fewest = min(perfect, key=lambda r: (r["n_cds"] * r["cd_length"], r["n_cds"]), default=None)
    # Reproduced where a few, short budget balances in every run; partly where one
    # balances in some runs; a large budget balancing says nothing of the claim.
    small = [r for r in mine if r["runs"] and r["n_cds"] * r["cd_length"] <= _FEW_STATES]
    if not any(r["runs"] for r in mine):
        verdict = NOT_MEASURED
    elif not small:
        verdict = NOT_TESTED
    elif any(r["successes"] == r["runs"] for r in small):
        verdict = REPRODUCED
    else:
        verdict = PARTLY if any(r["successes"] for r in small) else NOT_REPRODUCED
    best = max(small, key=lambda r: r["successes"] / r["runs"], default=None)
    best_text = (
        f"; the best budget of at most {_FEW_STATES} states: {best['n_cds']} x "
        f"{best['cd_length']} ({best['cd_start']} start), "
        f"{runs_text(best['successes'], best['runs'])} balance"
        if best is not None and best is not fewest else ""
    )
    return Claim(
        ex.BICYCLE,
        "few, short CDs are enough (Fig. 2)" + where,
        "20 x 5 (random), 1 x 5 (equilibrium)",
        (
            f"the smallest CD budget where every run balances: {fewest['n_cds']} "
            f"CD{'s' if fewest['n_cds'] != 1 else ''} x {fewest['cd_length']} states "
            f"({fewest['cd_start']} start, "
            f"{runs_text(fewest['runs'])})"
            if fewest
            else "no CD budget of this grid balances in every run"
        ) + best_text,
        verdict,
    )


# Fig. 3 ---------------------------------------------------------------------------------------


def _maps(rows: Rows) -> list[Claim]:
    name = ex.MAPS
    done = [r for r in rows if r["status"] == "finished"]
    if not done:
        return [Claim(name, "the maps of Fig. 3", "-", "no finished runs")]

    def mean(key: str) -> float:
        return sum(r[key] for r in done) / len(done)

    u, sarsa = mean("u_roughness"), mean("sarsa_value_roughness")
    pi_q, pi_s, pi_u = (mean(f"{p}_boundary_fraction") for p in ("pi_q", "pi_sarsa", "pi_u"))
    reached = sum(bool(r["trajectory_goal_reached"]) for r in done)
    steps = ", ".join(str(r["trajectory_steps"]) for r in done)
    return [
        Claim(
            name,
            "U is very smooth compared to SARSA's value (Fig. 3.b-c)",
            "qualitative (pictures)",
            f"roughness, the mean absolute Laplacian of each map scaled to [0, 1] (lower is "
            f"smoother): U {format_number(u)}, SARSA's value {format_number(sarsa)}",
            QUALITATIVE if u < sarsa else NOT_REPRODUCED,
        ),
        Claim(
            name,
            "pi_Q is much simpler than SARSA's policy (Fig. 3.e-f)",
            "qualitative (pictures)",
            f"share of neighbouring grid cells whose actions differ (lower is simpler): pi_Q "
            f"{format_number(pi_q)}, SARSA {format_number(pi_s)} (pi_U {format_number(pi_u)})",
            QUALITATIVE if pi_q < pi_s else NOT_REPRODUCED,
        ),
        Claim(
            name,
            "a typical model-free AIPoL trajectory reaches the goal (Fig. 3.d)",
            "reaches it",
            f"it reaches the goal in {runs_text(reached, len(done))} (in {steps} steps)",
            _share(reached, len(done)),
        ),
    ]


# Fig. 4 ---------------------------------------------------------------------------------------


def _pool(rows: Rows, cells: bool = True) -> str:
    runs = sum(r["runs"] for r in rows)
    if not runs:
        return "no finished runs"
    successes = sum(r["successes"] for r in rows)
    mean_time = _time_up_for_good(rows)
    time_text = (
        f"; up for good after {mean_time:.1f} s on average" if mean_time is not None else ""
    )
    text = f"{runs_text(successes, runs)} swing up and stay up{time_text}"
    if not cells:  # a control's C and 1/sigma^2 fit nothing: its U is constant
        return text
    listed = "; ".join(
        f"C {r['C']:g}, 1/sigma^2 {r['gamma']:g}: {r['successes']} of {r['runs']}" for r in rows
    )
    return f"{text} (cells: {listed})"


def _time_up_for_good(rows: Rows) -> float | None:
    """The mean time up for good over the runs of ``rows`` that stay up (None if none)."""
    timed = [r for r in rows if r["time_up_for_good_mean"] is not None and r["successes"]]
    if not timed:
        return None
    total = sum(r["time_up_for_good_mean"] * r["successes"] for r in timed)
    return total / sum(r["successes"] for r in timed)


def _pool_verdict(rows: Rows) -> str:
    return _share(sum(r["successes"] for r in rows), sum(r["runs"] for r in rows))


def _neighbours(rows: Rows, C: float, gamma: float) -> list[Mapping[str, Any]]:
    """The grid cells one step from (C, gamma) in C, in 1/sigma^2 or both."""
    Cs, gammas = sorted({r["C"] for r in rows}), sorted({r["gamma"] for r in rows})
    if C not in Cs or gamma not in gammas:
        return []
    i, j = Cs.index(C), gammas.index(gamma)
    near = {
        (Cs[a], gammas[b])
        for a in range(max(i - 1, 0), min(i + 2, len(Cs)))
        for b in range(max(j - 1, 0), min(j + 2, len(gammas)))
    } - {(C, gamma)}
    return [r for r in rows if (r["C"], r["gamma"]) in near]


def _pendulum(rows: Rows) -> list[Claim]:
    name = ex.PENDULUM
    if not rows:
        return [Claim(name, "sensitivity to C and 1/sigma^2 (Fig. 4)", "-", "no finished runs")]
    claims = []
    def reading(row: Mapping[str, Any]) -> tuple[str, str]:
        return row.get("cds", "paper"), row.get("units", "scaled")

    for cds, units in sorted({reading(r) for r in rows}):
        mine = [r for r in rows if reading(r) == (cds, units)]
        claims += _pendulum_reading(name, cds, units, mine)
    return claims


def _pendulum_reading(name: str, cds: str, units: str, rows: Rows) -> list[Claim]:
    """The claims of Fig. 4 on one reading of the kernel's units (and one CD recipe)."""
    tag = f"[{units} units, {cds} CDs] "
    grid = [r for r in rows if not r.get("control", False)]
    controls = [r for r in rows if r.get("control", False)]
    claims = _pendulum_paper_cells(name, tag, grid)
    default = _pendulum_default(name, tag, cds, grid)
    if default is not None:
        claims.append(default)
    if controls:
        claims.append(_pendulum_control(name, tag, grid, controls))
    return claims + _pendulum_kernels(name, tag, grid)


def _pendulum_paper_cells(name: str, tag: str, grid: Rows) -> list[Claim]:
    """The paper's cells: C = 1 with 1/sigma^2 in [1.7, 2.7], both very small, Table 1's."""
    claims = []
    good = [r for r in grid if r["C"] == 1.0 and 1.7 <= r["gamma"] <= 2.7]
    if good:
        verdict = _pool_verdict(good)
        mean_time = _time_up_for_good(good)
        # "About 3 s": within a factor 1.5 of it; slower, the swing-up holds but not the time.
        if verdict == REPRODUCED and mean_time is not None and mean_time > 4.5:
            verdict = PARTLY
        claims.append(
            Claim(
                name,
                tag + "C = 1, 1/sigma^2 in [1.7, 2.7]: up in about 3 s, and stays",
                "success, 3 s",
                _pool(good),
                verdict,
            )
        )
    # 'Very small' is not given a number: the cells of C <= 1e-3 and 1/sigma^2 <= 0.5.
    small = [r for r in grid if r["C"] <= 1e-3 and r["gamma"] <= 0.5]
    if small:
        claims.append(
            Claim(
                name,
                tag + "C and 1/sigma^2 both very small (C <= 1e-3, 1/sigma^2 <= .5): success",
                "success",
                _pool(small),
                _pool_verdict(small),
            )
        )
    paper_C, paper_gamma = TABLE_1["pendulum"]["u_C"], TABLE_1["pendulum"]["u_gamma"]
    table_1 = [r for r in grid if r["C"] == paper_C and r["gamma"] == paper_gamma]
    if table_1:
        claims.append(
            Claim(
                name,
                tag + f"Table 1's C = {paper_C:g}, 1/sigma^2 = {paper_gamma:g}: success",
                "success",
                _pool(table_1),
                _pool_verdict(table_1),
            )
        )
    return claims


def _pendulum_default(name: str, tag: str, cds: str, grid: Rows) -> Claim | None:
    """This package's default cell and its neighbours (None if the grid misses it)."""
    default = AIPoLConfig.for_domain("pendulum")
    ranker = default.u.ranker
    mine = [r for r in grid if r["C"] == ranker.C and r["gamma"] == ranker.gamma]
    if not mine:
        return None
    near = _neighbours(grid, default.u.ranker.C, default.u.ranker.gamma)
    worst = min(near, key=lambda r: r["successes"] / max(r["runs"], 1)) if near else None
    worst_text = (
        f"; its worst neighbouring cell (C {worst['C']:g}, 1/sigma^2 {worst['gamma']:g}): "
        f"{runs_text(worst['successes'], worst['runs'])}"
        if worst
        else ""
    )
    verdict = _pool_verdict(mine)
    if verdict == REPRODUCED and worst and worst["successes"] < worst["runs"]:
        verdict = PARTLY
    return Claim(
        name,
        tag + f"this package's default C = {default.u.ranker.C:g}, 1/sigma^2 = "
        f"{default.u.ranker.gamma:g} ({default.planner.lookahead}-step look-ahead, tail "
        f"{default.planner.tail}; aipol_mj.aipol.config.DEVIATIONS)"
        + (", with Fig. 4's CD" if cds == "paper" else "")
        + ": it and its neighbouring cells succeed",
        NOT_IN_PAPER,
        _pool(mine) + worst_text,
        verdict,
        beyond=True,
    )


def _pendulum_control(name: str, tag: str, grid: Rows, controls: Rows) -> Claim:
    """The control: a constant U through the same planner fails where U succeeds."""
    learned = sum(r["successes"] for r in grid) / max(sum(r["runs"] for r in grid), 1)
    failed = sum(r["runs"] - r["successes"] for r in controls)
    total = sum(r["runs"] for r in controls)
    verdict = _share(failed, total)
    if verdict == PARTLY and 1 - failed / total >= learned:
        verdict = NOT_REPRODUCED  # the constant U does as well as the learned ones
    return Claim(
        name,
        tag + "control: the same planner on a constant U fails (U does the work)",
        NOT_IN_PAPER,
        _pool(controls, cells=False),
        verdict,
        beyond=True,
    )


def _pendulum_kernels(name: str, tag: str, grid: Rows) -> list[Claim]:
    """The widest kernel reaches the top then falls; the narrowest never reaches it."""
    gammas = sorted({r["gamma"] for r in grid})
    if len(gammas) <= 1:
        return []
    wide = [r for r in grid if r["gamma"] == gammas[0]]
    reached, successes = sum(r["reached_up"] for r in wide), sum(r["successes"] for r in wide)
    runs = sum(r["runs"] for r in wide)
    narrow = [r for r in grid if r["gamma"] == gammas[-1]]
    reached_narrow = sum(r["reached_up"] for r in narrow)
    runs_narrow = sum(r["runs"] for r in narrow)
    return [
        Claim(
            name,
            tag + f"widest kernel (1/sigma^2 = {gammas[0]:g}): up, then falls over",
            "reaches the top, falls on the other side",
            f"{runs_text(reached, runs)} reach the up-state; {successes} of them stay up",
            _share(reached - successes, runs),
        ),
        Claim(
            name,
            tag + f"narrowest kernel (1/sigma^2 = {gammas[-1]:g}): no generalisation, "
            "never up",
            "does not reach the top",
            f"{runs_text(reached_narrow, runs_narrow)} reach the up-state",
            _share(runs_narrow - reached_narrow, runs_narrow),
        ),
    ]
