"""Self-stability of the MuJoCo bicycle against the Whipple benchmark (Meijaard et al. 2007).

For each physics timestep asked for (the model's, 0.005 s, by default with 0.01 and 0.0025 s
beside it), MuJoCo's linearization of the uncontrolled bicycle (``mjd_transitionFD`` about
straight, upright rolling, `aipol_mj.suite.bicycle.lean_steer_eigenvalues`) gives the weave,
capsize and castor eigenvalues over a grid of speeds; the weave speed (where the weave
oscillation stops growing) and the capsize speed (where the capsize mode starts to) are found
by bisection and printed beside those of the benchmark's linear model, 4.292 and 6.024 m/s. The
weave speed must lie within 0.3 m/s of the benchmark's. A nonlinear check follows: the growth
rate of the roll oscillation after a small kick, simulated for a few seconds, against the
linearized weave, near the weave speed. Also printed: mj_step microseconds of each timestep.

    python benchmarks/bicycle_stability.py [--timesteps 0.01 0.005 0.0025]
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from aipol_mj.suite import bicycle

# The benchmark's linear model M q'' + v C1 q' + (g K0 + v^2 K2) q = 0, q = (lean, steer),
# as published (Meijaard et al. 2007, Sec. 6).
_M = np.array([[80.81722, 2.31941332208709], [2.31941332208709, 0.29784188199686]])
_C1 = np.array([[0.0, 33.86641391492494], [-0.85035641456978, 1.68540397397560]])
_K0 = np.array([[-80.95, -2.59951685249872], [-2.59951685249872, -0.80329488458618]])
_K2 = np.array([[0.0, 76.59734589573222], [0.0, 2.65431523794604]])
_GRAVITY = 9.81
_WEAVE_SPEED, _CAPSIZE_SPEED = 4.292, 6.024  # m/s, the benchmark's (Sec. 7)
_TOLERANCE = 0.3  # m/s


def benchmark_eigenvalues(speed: float) -> np.ndarray:
    """Eigenvalues of the benchmark's linear model at ``speed``, sorted by real part."""
    stiffness = _GRAVITY * _K0 + speed**2 * _K2
    inverse = np.linalg.inv(_M)
    system = np.block(
        [[np.zeros((2, 2)), np.eye(2)], [-inverse @ stiffness, -inverse @ (speed * _C1)]]
    )
    return np.sort_complex(np.linalg.eigvals(system))


def weave_growth(eigenvalues: np.ndarray) -> float:
    """Real part of the weave pair; -inf where there is none (below about 0.7 m/s)."""
    oscillating = eigenvalues[np.abs(eigenvalues.imag) > 1e-6]
    return float(oscillating.real.max()) if len(oscillating) else -np.inf


def capsize_rate(eigenvalues: np.ndarray) -> float:
    """The real mode nearest zero (capsize above the weave speed); NaN where none is found."""
    real = eigenvalues[np.abs(eigenvalues.imag) <= 1e-6].real
    return float(real[np.argmin(np.abs(real))]) if len(real) else float("nan")


def crossing(rate, low: float, high: float, tolerance: float = 1e-3) -> float:
    """The speed in [low, high] where ``rate(speed)`` changes sign, by bisection.

    A NaN rate (the mode too close to zero to be told from the neutral ones) counts as the
    crossing itself.
    """
    rate_low = rate(low)
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        rate_middle = rate(middle)
        if np.isnan(rate_middle):
            return middle
        if np.sign(rate_middle) == np.sign(rate_low):
            low, rate_low = middle, rate_middle
        else:
            high = middle
    return 0.5 * (low + high)


def simulated_weave_growth(speed: float, timestep: float, seconds: float = 6.0) -> float:
    """Growth rate (1/s) of the lean oscillation after a small lean-rate kick, simulated.

    The slope of log |lean| through the oscillation's peaks after the first second, when the
    fast castor mode has died out. Near the weave speed the capsize mode dies out faster than
    the weave, so the peaks follow the weave alone.
    """
    physics = bicycle.benchmark_physics(timestep)
    physics.set_rolling_state(tilt_rate=0.002, speed=speed)
    times, leans = [], []
    for _ in range(int(round(seconds / timestep))):
        physics.step()
        times.append(physics.data.time)
        leans.append(physics.tilt())
    leans, times = np.abs(np.array(leans)), np.array(times)
    peaks = [i for i in range(1, len(leans) - 1) if leans[i - 1] < leans[i] >= leans[i + 1]]
    peaks = [i for i in peaks if times[i] > 1.0]
    return float(np.polyfit(times[peaks], np.log(leans[peaks]), 1)[0])


def mj_step_us(timestep: float, repeats: int = 7, steps: int = 2000) -> float:
    """Median microseconds of one mj_step of the bicycle rolling upright at 5 m/s."""
    physics = bicycle.benchmark_physics(timestep)
    physics.set_rolling_state(speed=5.0)
    model, data = physics.model.ptr, physics.data.ptr
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    samples = []
    for _ in range(repeats):
        mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        start = time.perf_counter()
        mujoco.mj_step(model, data, steps)
        samples.append((time.perf_counter() - start) / steps * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = bicycle.benchmark_physics().timestep()
    parser.add_argument("--timesteps", type=float, nargs="+", default=[0.01, default, 0.0025])
    args = parser.parse_args()

    speeds = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    print("Benchmark linear model (Meijaard et al. 2007), eigenvalues in 1/s:")
    for speed in speeds:
        modes = benchmark_eigenvalues(speed)
        print(f"  v = {speed:3.1f} m/s  " + "  ".join(f"{z:.3f}" for z in modes))
    print(f"  weave speed {_WEAVE_SPEED} m/s, capsize speed {_CAPSIZE_SPEED} m/s\n")

    failures = []
    for timestep in args.timesteps:
        def eigenvalues(speed: float, timestep: float = timestep) -> np.ndarray:
            return bicycle.lean_steer_eigenvalues(speed, bicycle.benchmark_physics(timestep))

        marker = "  (the model's)" if timestep == default else ""
        print(f"MuJoCo, timestep {timestep} s{marker}, eigenvalues in 1/s:")
        for speed in speeds:
            print(f"  v = {speed:3.1f} m/s  " + "  ".join(f"{z:.3f}" for z in eigenvalues(speed)))
        weave = crossing(lambda v: weave_growth(eigenvalues(v)), 3.5, 5.0)
        capsize = crossing(lambda v: capsize_rate(eigenvalues(v)), 5.0, 7.5)
        print(
            f"  weave speed {weave:.3f} m/s ({weave - _WEAVE_SPEED:+.3f}), "
            f"capsize speed {capsize:.3f} m/s ({capsize - _CAPSIZE_SPEED:+.3f}), "
            f"mj_step {mj_step_us(timestep):.1f} us"
        )
        for speed in (3.8, 4.0, 4.3, 4.6):
            linear = weave_growth(eigenvalues(speed))
            simulated = simulated_weave_growth(speed, timestep)
            print(
                f"  v = {speed} m/s  weave growth: linearized {linear:+.3f}/s, "
                f"simulated {simulated:+.3f}/s, benchmark "
                f"{weave_growth(benchmark_eigenvalues(speed)):+.3f}/s"
            )
        if abs(weave - _WEAVE_SPEED) > _TOLERANCE:
            failures.append(timestep)
        print()
    if failures:
        raise SystemExit(f"weave speed off by more than {_TOLERANCE} m/s at timesteps {failures}")
    print(f"weave speed within {_TOLERANCE} m/s of the benchmark's at every timestep")


if __name__ == "__main__":
    main()
