"""Fit time and pair accuracy of RankSVM on counter-demonstrations, against the usual baseline.

    python benchmarks/ranking.py            # full run (several minutes: the baseline is slow)
    python benchmarks/ranking.py --quick    # fewer repeats, no baseline at T = 1,000

For each CD of T = 300, 1,000 and 10,000 states (the synthetic damped pendulum of
:func:`oscillator_cd`, and real CDs of the suite's pendulum and mountain car from
:func:`suite_cd` when ``aipol_mj.suite`` is importable), prints RankSVM's fit time (median
of several runs) and pair accuracy on the CD, and at T = 300 and 1,000 the same for the
baseline a user would write: the pairwise transform (every pair, as a difference of
features, with random signs) of scikit-learn's Nystroem features, fed to LinearSVC with the
hinge loss. Then the time ratio baseline / RankSVM, the ratio t(10,000) / t(1,000), what the
Nystroem approximation costs at T = 1,000 against the exact kernel, and the paper's Table 1
settings. Every figure is measured in this run, on this machine.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.kernel_approximation import Nystroem
from sklearn.svm import LinearSVC
from threadpoolctl import threadpool_limits

from aipol_mj.ranking import RankSVM, median_gamma, pair_accuracy

C, GAMMA = 1.0, "median"


def oscillator_cd(T: int, horizon: float = 60.0, damping: float = 0.08) -> np.ndarray:
    """A synthetic CD: a damped pendulum released near upright, losing energy for ``horizon``
    seconds, sampled at T states; features (cos theta, sin theta, theta_dot / (2 sqrt(g)))
    lie in [-1, 1]. The same motion at every T (finer sampling for larger T)."""
    dt = horizon / T
    sub = max(1, int(np.ceil(dt / 0.005)))
    h = dt / sub
    th, om = np.pi - 0.05, 0.0
    rows = np.empty((T, 3))
    for t in range(T):
        rows[t] = np.cos(th), np.sin(th), om / (2 * np.sqrt(9.81))
        for _ in range(sub):  # semi-implicit Euler
            om += h * (-9.81 * np.sin(th) - damping * om)
            th += h * om
    return rows


def suite_cd(domain: str, task: str, T: int) -> np.ndarray | None:
    """Hook for real CDs: T states of ``domain``/``task`` from its target start under the
    neutral action, as the task's kernel features; None when the suite is not available."""
    try:
        from aipol_mj import suite
        from aipol_mj.aipol.value.features import StateFeatures
        from aipol_mj.suite.environment import neutral_action
    except ImportError:
        return None
    env = suite.load(domain, task, task_kwargs={"start": "target", "random": 0,
                                                "time_limit": float("inf")})
    actions = np.asarray(env.task.actions)
    neutral = actions[neutral_action(actions)]
    step = env.reset()
    obs = []
    for _ in range(T):
        obs.append(np.concatenate([np.ravel(v) for v in step.observation.values()]))
        if step.last():
            break
        step = env.step(neutral)
    obs = np.asarray(obs)
    return StateFeatures.for_task(env.task, obs)(obs)


def timed(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall-clock and median CPU seconds (this process, all threads) of ``fn()``.

    The machine is shared: CPU time shows what a run costs when others load the cores.
    """
    wall, cpu, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu)), out


def fit_ranksvm(X: np.ndarray, **params) -> RankSVM:
    y = -np.arange(len(X), dtype=float)
    return RankSVM(**{"C": C, "gamma": GAMMA, "random_state": 0, **params}).fit(X, y)


def fit_baseline(X: np.ndarray, gamma: float, n_components: int) -> np.ndarray:
    """Pairwise transform of Nystroem features + LinearSVC(hinge), the same objective and
    kernel landmarks count as RankSVM; returns the scores. Holds T^2/2 x m features."""
    T = len(X)
    with threadpool_limits(limits=1, user_api="blas"):  # as RankSVM runs its products
        phi = Nystroem(gamma=gamma, n_components=n_components,
                       random_state=0).fit_transform(X)
    i, j = np.triu_indices(T, 1)  # i earlier than j: i ranks higher
    sign = np.where(np.random.default_rng(0).random(i.size) < 0.5, 1.0, -1.0)
    Z = phi[i]
    Z -= phi[j]
    Z *= sign[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # it does not converge: reported
        svc = LinearSVC(loss="hinge", C=C, fit_intercept=False, dual=True,
                        random_state=0).fit(Z, sign)
    return phi @ svc.coef_.ravel()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="2 repeats, no baseline at T = 1,000, synthetic CD only")
    args = parser.parse_args()
    repeats = {300: 5, 1000: 5, 10000: 3}
    base_repeats = {300: 3, 1000: 1}
    if args.quick:
        repeats = {300: 2, 1000: 2, 10000: 1}
        base_repeats = {300: 1}

    sources = [("synthetic oscillator", oscillator_cd)]
    if not args.quick and suite_cd("pendulum", "swingup", 2) is not None:
        sources += [("pendulum swingup", lambda T: suite_cd("pendulum", "swingup", T)),
                    ("mountain_car climb", lambda T: suite_cd("mountain_car", "climb", T))]

    print(f"RankSVM(C={C}, gamma={GAMMA!r}), default n_components m; baseline: Nystroem(m) "
          f"pairwise transform + LinearSVC(hinge, C={C}); times in s, medians of 'runs'")
    head = (f"{'CD':<20} {'T':>6} {'pairs':>10} {'m':>4} {'fit s':>7} {'cpu s':>7} {'runs':>4}"
            f" {'iter':>4} {'acc':>8} | {'base s':>7} {'cpu s':>7} {'runs':>4} {'base acc':>8}"
            f" {'ratio':>6}")
    print(head)
    print("-" * len(head))
    for name, make in sources:
        wall, cpu = {}, {}
        for T in (300, 1000, 10000):
            X = make(T)
            wall[T], cpu[T], est = timed(lambda X=X: fit_ranksvm(X), repeats[T])
            y = -np.arange(len(X), dtype=float)
            line = (f"{name:<20} {len(X):>6} {len(X) * (len(X) - 1) // 2:>10} "
                    f"{est.n_components_:>4} {wall[T]:>7.3f} {cpu[T]:>7.3f} {repeats[T]:>4} "
                    f"{est.n_iter_:>4} {est.score(X, y):>8.5f} |")
            if T in base_repeats:
                bw, bc, scores = timed(lambda X=X, g=est.gamma_, m=est.n_components_:
                                       fit_baseline(X, g, m), base_repeats[T])
                line += (f" {bw:>7.2f} {bc:>7.2f} {base_repeats[T]:>4} "
                         f"{pair_accuracy(y, scores):>8.5f} {bw / wall[T]:>5.0f}x")
            print(line, flush=True)
        print(f"{name:<20} t(10,000) / t(1,000) = {wall[10000] / wall[1000]:.1f} wall, "
              f"{cpu[10000] / cpu[1000]:.1f} cpu (10x the states, 100x the pairs)", flush=True)

    X = oscillator_cd(1000)
    y = -np.arange(1000, dtype=float)
    g = median_gamma(X, 0)
    print(f"\nNystroem cost at T = 1,000 (synthetic, gamma = {g:.3g}), against the exact kernel:")
    for label, m in (("exact (m = 1000)", 1000), ("auto (m = 500)", "auto"),
                     ("m = 200", 200), ("m = 100", 100)):
        t, _, est = timed(lambda m=m: fit_ranksvm(X, n_components=m), repeats[1000])
        if m == 1000:
            ref = est.objective_
        print(f"  {label:<17} fit {t:6.3f} s  objective {est.objective_:.6g} "
              f"({(est.objective_ - ref) / ref:+.1e} rel.)  acc {est.score(X, y):.5f}")

    print("\nPaper Table 1 settings, synthetic CD of T = 1,000:")
    for label, c, gam in (("pendulum", 1e-5, 0.5), ("mountain car/bicycle", 1e3, 1e-3),
                          ("C = 1e3, gamma = 0.5", 1e3, 0.5)):
        t, _, est = timed(lambda c=c, gam=gam: fit_ranksvm(X, C=c, gamma=gam), repeats[1000])
        print(f"  {label:<22} C={c:g} gamma={gam:g}: fit {t:6.3f} s, {est.n_iter_} iter, "
              f"rel. gap {est.duality_gap_ / est.objective_:.1e}, acc {est.score(X, y):.5f}")


if __name__ == "__main__":
    main()
