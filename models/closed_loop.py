"""In-process closed loop of plant, E-SSPC and H∞ (no FMI): the reference for co-simulation.

Step semantics (the co-simulation master's, docs/scenarios.md "Stepping"): at each base step
t_k = k·h the E-SSPC (every T/h steps) and then the H∞ controller compute from the plant state
at t_k, their outputs are held over [t_k, t_k + h), and the plant integrates over
[t_k, t_k + h] with its inputs held. This is Gauss–Seidel in the order mpc → hinf → plant: a
digital controller without computation delay.

With a wind model (``ClosedLoopConfig.wind``) the wind is sampled like a controller, at every
base step from the plant's velocity at t_k, and its drag force is the plant's disturbance force
over [t_k, t_k + h) (the wind FMU connected to the plant's ``dist_fx`` … inputs).

Recording: row k holds t_k, the plant state at t_k and the controller outputs applied over
[t_k, t_k + h); the last row (t = stop time) repeats the held outputs. Columns are named
``instance.variable``, like those of the master's ``results.csv``, with the instances
``plant``, ``mpc``, ``hinf`` and ``wind`` and the FMUs' variable names (docs/fmus.md).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .parameters import (
    DISTURBANCE_CHANNELS,
    ROTOR_EFFICIENCY_CHANNELS,
    STATE_NAMES,
    DisturbanceStep,
    ESSPCParameters,
    HinfParameters,
    InitialState,
    ParameterError,
    QuadrotorParameters,
    RotorLimits,
    paper_disturbances,
)
from .trajectories import Helix, Trajectory
from .wind import WindParameters

MPC_OUTPUTS = ("U1", "phi_ref", "theta_ref", "psi_ref", "x_ref", "y_ref", "z_ref")
HINF_OUTPUTS = ("tau_phi", "tau_theta", "tau_psi", "phi_d", "theta_d", "psi_d")
WIND_OUTPUTS = ("dist_fx", "dist_fy", "dist_fz", "wind_x", "wind_y", "wind_z")


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Everything that defines one in-process run.

    Attributes
    ----------
    plant : QuadrotorParameters
        The true vehicle.
    initial_state : InitialState
        Plant state at t = 0.
    esspc : ESSPCParameters
        E-SSPC tuning and nominal mass.
    hinf : HinfParameters
        H∞ tuning and nominal inertia.
    trajectory : Trajectory
        Reference.
    disturbances : tuple of DisturbanceStep
        Persistent steps of the plant's disturbance inputs and rotor efficiencies.
    step : float
        Base step: the H∞ sample time and the plant's exchange step (s).
    plant_internal_step : float
        Largest RK4 step inside the plant (s).
    stop_time : float
        End of the run (s).
    rotor_limits : RotorLimits or None
        Rotor-level mode of the plant (off by default).
    wind : WindParameters or None
        Wind on the vehicle (none by default); its force replaces the disturbance forces.
    """

    plant: QuadrotorParameters = QuadrotorParameters()
    initial_state: InitialState = InitialState()
    esspc: ESSPCParameters = ESSPCParameters()
    hinf: HinfParameters = HinfParameters()
    trajectory: Trajectory = field(default_factory=Helix)
    disturbances: tuple[DisturbanceStep, ...] = field(default_factory=paper_disturbances)
    step: float = 1e-3
    plant_internal_step: float = 1e-3
    stop_time: float = 40.0
    rotor_limits: RotorLimits | None = None
    wind: WindParameters | None = None


@dataclass
class ClosedLoopResult:
    """Recorded run: ``time`` (s) and one array per ``instance.variable`` column.

    ``result["plant.x"]`` is ``result.columns["plant.x"]``.

    Attributes
    ----------
    time : array of shape (n + 1,)
        The instants t_k = k·h, k = 0 … n, up to the stop time (s).
    columns : dict of str to array of shape (n + 1,)
        Column name (``plant.x``, ``mpc.U1``, ``hinf.tau_phi``, ``plant.dist_fx``,
        ``wind.wind_x`` …) → its values at the rows of ``time``, in the variable's SI unit
        (docs/fmus.md).
    """

    time: np.ndarray
    columns: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def steps_per_sample(sample_time: float, step: float, name: str = "sample_time") -> int:
    """Integer ratio sample_time / step, or a ParameterError naming the parameter.

    Parameters
    ----------
    sample_time : float
        A duration that must be a whole number ≥ 1 of steps (s), to within 1e-9 relative.
    step : float
        The base step (s), > 0.
    name : str
        The parameter ``sample_time`` stands for, named in the error.

    Returns
    -------
    int
        round(sample_time / step), ≥ 1.
    """
    ratio = round(sample_time / step)
    if ratio < 1 or abs(ratio * step - sample_time) > 1e-9 * sample_time:
        raise ParameterError(f"parameter '{name}' = {sample_time} s must be an integer multiple "
                             f"of the step {step} s")
    return ratio


def simulate(config: ClosedLoopConfig = ClosedLoopConfig(),
             compiled: bool | None = None) -> ClosedLoopResult:
    """Run the closed loop of ``config`` and return the recorded table.

    Parameters
    ----------
    config : ClosedLoopConfig
        The run.
    compiled : bool or None
        Step the plant, the H∞ controller, the wind and the E-SSPC
        (:func:`.kernels.esspc_controller`) with the C kernels (True), in pure Python (False),
        or as :func:`.kernels.use_compiled` decides (None: the kernels when they are
        built, unless ``QUADCOSIM_KERNELS=python``). Both give the same bits. Compiled and
        without wind, the steps between two E-SSPC samples or disturbance steps run in one C
        call (:func:`.kernels.closed_loop_run`); the Python loop below is its reference.
    """
    h = config.step
    mpc_every = steps_per_sample(config.esspc.sample_time, h)
    n_steps = steps_per_sample(config.stop_time, h, "stop_time")
    for d in config.disturbances:
        if d.channel not in DISTURBANCE_CHANNELS + ROTOR_EFFICIENCY_CHANNELS:
            raise ParameterError(f"disturbance channel must be one of {DISTURBANCE_CHANNELS} "
                                 f"or {ROTOR_EFFICIENCY_CHANNELS}, got {d.channel!r}")
        if d.channel in ROTOR_EFFICIENCY_CHANNELS and config.rotor_limits is None:
            raise ParameterError(f"a {d.channel} step needs the plant's rotor mode "
                                 "(rotor_limits)")
        if config.wind is not None and d.channel in DISTURBANCE_CHANNELS[:3]:
            raise ParameterError(f"a {d.channel} step cannot be combined with the wind, whose "
                                 "drag force drives the plant's disturbance forces")
    compiled = kernels.use_compiled(compiled)
    plant = kernels.quadrotor_plant(config.plant, config.initial_state,
                                    config.plant_internal_step, config.rotor_limits,
                                    compiled=compiled)
    mpc = kernels.esspc_controller(config.esspc, config.trajectory, compiled=compiled)
    hinf = kernels.hinf_controller(config.hinf, h, compiled=compiled)
    if compiled and config.wind is None and kernels.substeps_usable(h, plant.internal_step):
        data = _run_compiled(config, plant, mpc, hinf, mpc_every, n_steps)
    else:
        data = _run_python(config, plant, mpc, hinf, mpc_every, n_steps, compiled)
    names = (["plant." + n for n in STATE_NAMES] + ["mpc." + n for n in MPC_OUTPUTS]
             + ["hinf." + n for n in HINF_OUTPUTS]
             + ["plant." + n for n in DISTURBANCE_CHANNELS]
             + (["wind." + n for n in WIND_OUTPUTS] if config.wind is not None else []))
    if not np.all(np.isfinite(data)):
        bad = int(np.argmax(~np.all(np.isfinite(data), axis=1)))
        raise FloatingPointError(f"closed loop diverged at t = {data[bad, 0]:.4f} s")
    return ClosedLoopResult(data[:, 0], {name: data[:, i + 1] for i, name in enumerate(names)})


def _initial_disturbances() -> dict[str, float]:
    return {**dict.fromkeys(DISTURBANCE_CHANNELS, 0.0),
            **dict.fromkeys(ROTOR_EFFICIENCY_CHANNELS, 1.0)}


def _apply(event: DisturbanceStep, disturbance: dict, plant) -> None:
    """One disturbance step; a rotor fault changes the mixer's efficiencies, as the plant FMU
    does when its tunable efficiencies change."""
    disturbance[event.channel] = event.value
    if event.channel in ROTOR_EFFICIENCY_CHANNELS:
        plant.set_rotor_efficiency(tuple(disturbance[c] for c in ROTOR_EFFICIENCY_CHANNELS))


def _run_python(config, plant, mpc, hinf, mpc_every: int, n_steps: int,
                compiled: bool = False) -> np.ndarray:
    """The loop of the module docstring, one base step at a time: the reference."""
    h = config.step
    wind = (kernels.wind_model(config.wind, h, compiled=compiled) if config.wind is not None
            else None)
    events = sorted(config.disturbances, key=lambda d: d.time)
    disturbance = _initial_disturbances()
    next_event = 0
    rows = []
    out = None
    airflow = None
    for k in range(n_steps + 1):
        t = k * h
        while next_event < len(events) and events[next_event].time <= t + 1e-9 * h:
            _apply(events[next_event], disturbance, plant)
            next_event += 1
        s = plant.state
        if k < n_steps:
            if k % mpc_every == 0:  # at the sample instant jT (as the E-SSPC FMU does)
                out = mpc.compute((k // mpc_every) * config.esspc.sample_time, s)
            tau = hinf.compute((out.phi_ref, out.theta_ref, out.psi_ref), s[6:9], s[9:12])
            if wind is not None:
                airflow = wind.sample(t, s[3:6])
        eta_d = hinf.last_reference[0]
        row = (t, *s, out.U1, out.phi_ref, out.theta_ref, out.psi_ref, out.x_ref, out.y_ref,
               out.z_ref, *tau, *eta_d, *(disturbance[c] for c in DISTURBANCE_CHANNELS))
        rows.append(row if wind is None else row + (*airflow["force"], *airflow["wind"]))
        if k < n_steps:
            force = (airflow["force"] if wind is not None else
                     (disturbance["dist_fx"], disturbance["dist_fy"], disturbance["dist_fz"]))
            plant.step(h, out.U1, tau, force,
                       (disturbance["dist_tau_phi"], disturbance["dist_tau_theta"],
                        disturbance["dist_tau_psi"]))
    return np.array(rows)


def _first_step(time: float, h: float, lo: int, n_steps: int) -> int:
    """The first k in [lo, n_steps] at which the Python loop applies an event at ``time``
    (its test ``time <= k·h + 1e-9·h``, evaluated the same way), n_steps + 1 if none."""
    if math.isnan(time) or time == math.inf:
        return n_steps + 1
    k = lo if time == -math.inf else max(lo, min(n_steps + 1, math.floor(time / h) - 1))
    while k > lo and time <= (k - 1) * h + 1e-9 * h:
        k -= 1
    while k <= n_steps and not time <= k * h + 1e-9 * h:
        k += 1
    return k


def _run_compiled(config, plant, mpc, hinf, mpc_every: int, n_steps: int) -> np.ndarray:
    """The same loop with the steps between two E-SSPC samples or events in C."""
    h = config.step
    events = sorted(config.disturbances, key=lambda d: d.time)
    at, k = [], 0
    for event in events:
        k = _first_step(event.time, h, k, n_steps)
        at.append(k)
    breaks = sorted({*range(0, n_steps, mpc_every), *(k for k in at if k < n_steps), n_steps})
    disturbance = _initial_disturbances()
    rows = np.empty((n_steps + 1, kernels.LOOP_ROW))
    held = (ctypes.c_double * 7)()
    held_disturbance = (ctypes.c_double * 6)()
    tau = (ctypes.c_double * 3)()
    next_event = 0
    for start, end in zip(breaks, breaks[1:] + [n_steps + 1]):
        while next_event < len(events) and at[next_event] == start:
            _apply(events[next_event], disturbance, plant)
            next_event += 1
        held_disturbance[:] = tuple(disturbance[c] for c in DISTURBANCE_CHANNELS)
        if start == n_steps:  # the last row repeats the held outputs
            rows[start] = (start * h, *plant.state, *held, *tau, *hinf.last_reference[0],
                           *held_disturbance)
            break
        if start % mpc_every == 0:
            out = mpc.compute((start // mpc_every) * config.esspc.sample_time, plant.state)
            held[:] = (out.U1, out.phi_ref, out.theta_ref, out.psi_ref, out.x_ref, out.y_ref,
                       out.z_ref)
        kernels.closed_loop_run(plant, hinf, held, held_disturbance, start, end - start, h,
                                rows[start:end], tau)
    return rows


__all__ = ["ClosedLoopConfig", "ClosedLoopResult", "HINF_OUTPUTS", "MPC_OUTPUTS", "WIND_OUTPUTS",
           "simulate", "steps_per_sample"]
