"""Benchmark of the in-process models: cost of one closed-loop step and of the paper run.

Prints microseconds per call of each piece and the wall time of the 40 s paper scenario,
all measured in this one process. Not a timed test: run it with ``make bench``.
"""

from __future__ import annotations

import time

from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.esspc import ESSPCController
from quadcosim.models.hinf import HinfAttitudeController
from quadcosim.models.parameters import ESSPCParameters, HinfParameters
from quadcosim.models.plant import QuadrotorPlant
from quadcosim.models.trajectories import Helix


def per_call(fn, n: int) -> float:
    """Best-of-3 mean wall time of ``fn()`` in microseconds."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - start) / n)
    return best * 1e6


def main() -> None:
    plant = QuadrotorPlant()
    hinf = HinfAttitudeController(HinfParameters(), 1e-3)
    mpc = ESSPCController(ESSPCParameters(), Helix())
    state = plant.state
    t_plant = per_call(lambda: plant.step(1e-3, 7.26, (0.001, 0.0, 0.0)), 5000)
    t_hinf = per_call(lambda: hinf.compute((0.01, 0.02, 1.0), state[6:9], state[9:12]), 5000)
    t_mpc = per_call(lambda: mpc.compute(1.0, state), 1000)
    config = ClosedLoopConfig()
    mpc_every = round(config.esspc.sample_time / config.step)
    start = time.perf_counter()
    simulate(config)
    wall = time.perf_counter() - start
    step = t_plant + t_hinf + t_mpc / mpc_every
    print(f"plant step (1 ms, RK4)   {t_plant:8.1f} us")
    print(f"H-infinity step          {t_hinf:8.1f} us")
    print(f"E-SSPC sample            {t_mpc:8.1f} us (every {mpc_every} steps)")
    print(f"closed-loop step (mean)  {step:8.1f} us -> 40 000 steps {step * 0.04:.2f} s")
    print(f"paper run, 40 s          {wall:8.2f} s wall (real-time factor {40 / wall:.1f}, "
          f"loop and recording overhead {wall / (step * 0.04):.2f}x the model calls)")


if __name__ == "__main__":
    main()
