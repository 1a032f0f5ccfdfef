"""The wind kernel (models/native/wind_kernel.c) gives the Python wind model's bits: numpy's
SeedSequence and PCG64 stream, Python's math.hypot, the Dryden filters' construction (every
matrix, signs of zeros included), long sample sequences for several parameter sets and seeds,
the state round trips in both directions, the construction's errors and non-finite filters,
and the wind scenarios' whole in-process runs."""

from __future__ import annotations

import ctypes
import math
import random
from pathlib import Path

import numpy as np
import pytest

from quadcosim.models import kernels
from quadcosim.models.closed_loop import simulate
from quadcosim.models.parameters import ParameterError
from quadcosim.models.wind import WindModel, WindParameters, low_altitude_turbulence

from ..conftest import assert_same_run

REPO = Path(__file__).resolve().parents[2]
LIB = kernels.library()

#: parameter sets of the comparisons: every part of the model on and off
CASES = {
    "defaults": WindParameters(),
    "mean wind only": WindParameters(mean=(2.0, -1.0, 0.3)),
    "sigma 0, gusts": WindParameters(mean=(1.0, 0.0, 0.0), gust_start=0.25,
                                     gust_duration=0.5, gust_amplitude=(0.0, 2.0, -1.5)),
    "scenario": WindParameters(mean=(2.0, 0.0, 0.0), airspeed=2.0, seed=8785,
                               **low_altitude_turbulence(1.5, 4.0), gust_start=1.0,
                               gust_duration=2.0, gust_amplitude=(0.0, 2.0, 0.0)),
    "everything": WindParameters(mean=(-1.5, 2.5, 0.2), sigma=(0.9, 0.3, 1.7),
                                 scale_length=(4.0, 0.7, 60.0), airspeed=3.3, seed=2**90 + 17,
                                 gust_start=0.1, gust_duration=0.3,
                                 gust_amplitude=(1.0, -0.5, 0.25), air_density=1.1,
                                 drag_area=(0.05, 0.02, 0.09), linear_drag=(0.1, 0.2, 0.3)),
    "one component": WindParameters(mean=(0.0, -3.0, 0.0), sigma=(0.0, 1.2, 0.0), seed=5),
}


def _bits(value) -> np.ndarray:
    return np.ascontiguousarray(value, dtype=np.float64).view(np.uint64)


def _same_filters(a: WindModel, b: WindModel) -> None:
    """The same matrices bit for bit (so -0.0 is not 0.0), the same turbulence axes."""
    for python, compiled in zip(a._filters, b._filters, strict=True):
        for x, y in zip(python, compiled, strict=True):
            assert x.shape == y.shape and np.array_equal(_bits(x), _bits(y))
    assert _bits(a._axes).tolist() == _bits(b._axes).tolist()


def _velocity(k: int) -> tuple[float, float, float]:
    return (0.8 * math.sin(0.003 * k), -0.5 + 0.2 * math.cos(0.011 * k), 0.1 * math.sin(0.07 * k))


def test_the_library_has_the_wind_kernel():
    assert LIB is not None, kernels.status()
    assert LIB.qc_wind_abi_version() == kernels.WIND_ABI_VERSION
    assert LIB.qc_wind_size() == ctypes.sizeof(kernels.WindStruct)
    assert type(kernels.wind_model(WindParameters(), 1e-3)) is kernels.CompiledWind
    assert type(kernels.wind_model(WindParameters(), 1e-3, compiled=False)) is WindModel


def _seeded(seed: int) -> tuple[int, int]:
    state, inc = (ctypes.c_uint64 * 2)(), (ctypes.c_uint64 * 2)()
    words = kernels._seed_words(seed)
    LIB.qc_pcg64_seed(ctypes.addressof(words), len(words), ctypes.addressof(state),
                      ctypes.addressof(inc))
    return state, inc


def test_seed_sequence_and_raw_stream_are_numpys():
    """PCG64(seed) through SeedSequence for one-word, many-word (more than the pool of 4) and
    edge seeds; then 2000 raw draws."""
    rng = random.Random(20)
    seeds = [*range(40), 2**31 - 1, 2**32 - 1, 2**32, 2**64 - 1, 2**64, 2**127 + 3,
             2**200 + 11, 8785, *(rng.getrandbits(rng.randint(1, 400)) for _ in range(200))]
    for seed in seeds:
        state, inc = _seeded(seed)
        expected = np.random.PCG64(seed).state["state"]
        assert (state[0] << 64 | state[1], inc[0] << 64 | inc[1]) == \
            (expected["state"], expected["inc"]), seed
    for seed in (0, 1, 8785, 2**200 + 11):
        state, inc = _seeded(seed)
        out = (ctypes.c_uint64 * 2000)()
        LIB.qc_pcg64_raw(ctypes.addressof(state), ctypes.addressof(inc),
                         ctypes.addressof(out), 2000)
        assert list(out) == np.random.PCG64(seed).random_raw(2000).tolist()


def test_hypot_is_pythons():
    """CPython 3.11's math.hypot (not libm's): random magnitudes over the whole range,
    subnormals, ties, signs, zeros and the non-finite cases."""
    rng = np.random.default_rng(3)
    pairs = [*rng.normal(size=(50_000, 2)),
             *(rng.normal(size=(50_000, 2)) * 10.0 ** rng.integers(-320, 308, size=(50_000, 2))),
             *(rng.integers(-100, 100, size=(20_000, 2)) * 0.1)]
    x = rng.normal(size=10_000)
    pairs += list(zip(x, x * (1 + 2**-52)))
    pairs += [(0.0, 0.0), (-0.0, 0.0), (3.0, 4.0), (5e-324, 5e-324), (1e308, 1e308),
              (1e-310, -3e-309), (0.0, -2.0), (math.inf, 1.0), (1.0, -math.inf),
              (math.nan, 1.0), (math.nan, math.inf)]
    for a, b in pairs:
        got, expected = LIB.qc_hypot(float(a), float(b)), math.hypot(a, b)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (a, b)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("step", [1e-3, 0.02, 0.5])
def test_construction_is_bit_identical(case, step):
    python, compiled = WindModel(CASES[case], step), kernels.CompiledWind(CASES[case], step)
    _same_filters(python, compiled)
    assert python.get_state() == compiled.get_state()


@pytest.mark.parametrize("case", list(CASES))
def test_long_sample_sequences_are_bit_identical(case):
    """20 000 samples (h = 1 ms: the gusts and many turbulence correlation times), with a
    varying vehicle velocity; the FMU's io_sampler on a value buffer gives the same."""
    params, h = CASES[case], 1e-3
    python, compiled = WindModel(params, h), kernels.CompiledWind(params, h)
    buffer = (ctypes.c_double * 9)()
    fmu = kernels.CompiledWind(params, h)
    advance = fmu.io_sampler(buffer, 0, 3)
    for k in range(20_000):
        t, velocity = k * h, _velocity(k)
        a, b = python.sample(t, velocity), compiled.sample(t, velocity)
        assert a == b, (k, a, b)
        buffer[:3] = velocity
        assert advance(t) and buffer[3:] == [*a["force"], *a["wind"]]
    assert python.turbulence() == compiled.turbulence()
    assert python.get_state() == compiled.get_state() == fmu.get_state()
    assert [s.tolist() for s in python.states] == [s.tolist() for s in compiled.states]


def test_the_cases_exercise_each_part():
    """The comparisons above see turbulence, gusts and the mean wind (no case is trivially
    equal)."""
    model = kernels.CompiledWind(CASES["everything"], 1e-3)
    winds = np.array([model.sample(k * 1e-3, (0.0, 0.0, 0.0))["wind"] for k in range(1000)])
    assert winds.std(axis=0).min() > 0.01
    gusts = kernels.CompiledWind(CASES["sigma 0, gusts"], 1e-3)
    y = [gusts.sample(k * 1e-3, (0.0, 0.0, 0.0))["wind"][1] for k in range(1000)]
    assert max(y) == pytest.approx(2.0) and y[0] == 0.0 and y[-1] == 0.0


@pytest.mark.parametrize("seed", [0, 1, 42, 8785, 2**40 + 3])
def test_seeds_give_the_python_stream(seed):
    params = WindParameters(sigma=(0.5, 0.5, 0.2), mean=(1.0, 2.0, 0.0), seed=seed)
    python, compiled = WindModel(params, 0.01), kernels.CompiledWind(params, 0.01)
    for k in range(3000):
        assert python.sample(k * 0.01, (0.1, 0.0, 0.0)) == compiled.sample(k * 0.01,
                                                                            (0.1, 0.0, 0.0))


def test_states_cross_between_the_implementations_and_reset():
    params = CASES["everything"]
    python, compiled = WindModel(params, 1e-3), kernels.CompiledWind(params, 1e-3)
    for k in range(500):
        python.sample(k * 1e-3, _velocity(k))
    compiled.set_state(python.get_state())  # a Python state continued in C
    for k in range(500, 1500):
        assert python.sample(k * 1e-3, _velocity(k)) == compiled.sample(k * 1e-3, _velocity(k))
    saved = compiled.get_state()
    python.reset()
    python.set_state(saved)  # and back
    again = kernels.CompiledWind(params, 1e-3)
    again.set_state(saved)
    for k in range(1500, 2000):
        a = python.sample(k * 1e-3, _velocity(k))
        assert a == compiled.sample(k * 1e-3, _velocity(k)) == again.sample(k * 1e-3,
                                                                              _velocity(k))
    compiled.reset()
    assert compiled.get_state() == WindModel(params, 1e-3).get_state()
    compiled.states = [[1.0], [2.0, 3.0], [4.0, 5.0]]
    assert [s.tolist() for s in compiled.states] == [[1.0], [2.0, 3.0], [4.0, 5.0]]


@pytest.mark.parametrize("change,error", [
    (lambda s: s.update(states=[[1.0], [2.0], [3.0, 4.0]]), ValueError),
    (lambda s: s.update(random=[1, 2]), TypeError),
    (lambda s: s["random"].update(bit_generator="MT19937"), ValueError),
    (lambda s: s["random"]["state"].update(state=-1), OverflowError),
    (lambda s: s["random"]["state"].update(inc=2**128), OverflowError),
    (lambda s: s["random"].pop("has_uint32"), KeyError),
])
def test_a_bad_state_is_refused_and_changes_nothing(change, error):
    model = kernels.CompiledWind(CASES["scenario"], 1e-3)
    model.sample(0.0, (0.0, 0.0, 0.0))
    before = model.get_state()
    bad = model.get_state()
    change(bad)
    with pytest.raises(error):
        model.set_state(bad)
    assert model.get_state() == before


@pytest.mark.parametrize("field,value,name", [
    ("sigma", (-1.0, 0.0, 0.0), "sigma_u"), ("scale_length", (1.0, 0.0, 1.0), "scale_length_v"),
    ("scale_length", (1.0, 1.0, math.inf), "scale_length_w"),
    ("airspeed", 0.0, "turbulence_airspeed"), ("seed", -1, "seed"),
    ("gust_start", math.nan, "gust_start"), ("gust_duration", 0.0, "gust_duration"),
    ("drag_area", (0.0, 0.0, -0.1), "drag_area_z"), ("linear_drag", (0.0, -1.0, 0.0),
                                                     "linear_drag_y"),
    ("mean", (math.inf, 0.0, 0.0), "mean_wind_x"), ("air_density", -1.0, "air_density"),
    ("gust_amplitude", (0.0, math.nan, 0.0), "gust_y"),
])
def test_bad_parameters_are_named_as_python_names_them(field, value, name):
    params = WindParameters(**{field: value})
    with pytest.raises(ParameterError) as python:
        WindModel(params, 1e-3)
    with pytest.raises(ParameterError) as compiled:
        kernels.CompiledWind(params, 1e-3)
    assert str(compiled.value) == str(python.value) and f"'{name}'" in str(python.value)
    if name != "seed":  # the native FMUs' check of the structure says the same
        c, expected = _structure(params, 1e-3), ctypes.c_char_p()
        found = LIB.qc_wind_check(ctypes.addressof(c), ctypes.addressof(expected))
        assert found.decode() == name
        assert f"must be {expected.value.decode()}, got" in str(python.value)


@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan, math.inf])
def test_a_bad_step_is_named_as_python_names_it(step):
    with pytest.raises(ParameterError) as python:
        WindModel(WindParameters(), step)
    with pytest.raises(ParameterError) as compiled:
        kernels.CompiledWind(WindParameters(), step)
    assert str(compiled.value) == str(python.value) and "'sample_time'" in str(python.value)
    c, expected = _structure(WindParameters(), step), ctypes.c_char_p()
    assert LIB.qc_wind_check(ctypes.addressof(c), ctypes.addressof(expected)) == b"sample_time"


def _structure(params: WindParameters, step: float) -> kernels.WindStruct:
    c = kernels.WindStruct()
    c.mean[:], c.sigma[:], c.scale_length[:] = params.mean, params.sigma, params.scale_length
    c.airspeed, c.gust_start, c.gust_duration = (params.airspeed, params.gust_start,
                                                 params.gust_duration)
    c.gust_amplitude[:], c.air_density, c.step = params.gust_amplitude, params.air_density, step
    c.drag_area[:], c.linear_drag[:] = params.drag_area, params.linear_drag
    return c


def test_good_parameters_pass_the_structures_check():
    for params in CASES.values():
        assert LIB.qc_wind_check(ctypes.addressof(_structure(params, 1e-3)),
                                 ctypes.addressof(ctypes.c_char_p())) is None


def _log_uniform(rng: random.Random, lo: float, hi: float) -> float:
    return 10.0 ** rng.uniform(lo, hi)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow warnings
def test_random_and_extreme_parameters_build_and_sample_as_python_does():
    """600 random parameter sets, some extreme (scale lengths, speeds and steps over 600
    decades, subnormal mean winds): where Python raises, the compiled model raises the same;
    where Python's filters are not finite, the compiled model copies them (the C refuses to
    build them) and samples the same; everywhere else the C builds every bit itself."""
    rng = random.Random(1978)
    built = raised = copied = 0
    for _ in range(600):
        def pick(usual, extreme, p=0.9):
            return usual() if rng.random() < p else extreme()

        sigma = tuple(0.0 if rng.random() < 0.2 else
                      pick(lambda: _log_uniform(rng, -3, 2), lambda: _log_uniform(rng, -300, 300))
                      for _ in range(3))
        lengths = tuple(pick(lambda: _log_uniform(rng, -3, 4),
                             lambda: rng.choice([_log_uniform(rng, -300, 300), 5e-324]), 0.93)
                        for _ in range(3))
        airspeed = pick(lambda: _log_uniform(rng, -3, 3), lambda: _log_uniform(rng, -300, 300))
        step = pick(lambda: _log_uniform(rng, -6, 2), lambda: _log_uniform(rng, -300, 300))
        mean = tuple(rng.choice([0.0, -0.0, rng.uniform(-10, 10),
                                 rng.choice([-1, 1]) * _log_uniform(rng, -320, 300)])
                     for _ in range(3))
        params = WindParameters(mean=mean, sigma=sigma, scale_length=lengths,
                                airspeed=airspeed, seed=rng.getrandbits(64))
        try:
            python = WindModel(params, step)
        except (ArithmeticError, np.linalg.LinAlgError) as error:
            raised += 1
            with pytest.raises(type(error)):
                kernels.CompiledWind(params, step)
            continue
        c = _structure(params, step)
        if LIB.qc_wind_build(ctypes.addressof(c)):
            copied += 1
            assert not all(np.isfinite(m).all() for f in python._filters for m in f)
        else:
            built += 1
        compiled = kernels.CompiledWind(params, step)
        _same_filters(python, compiled)
        for k in range(5):
            a, b = python.sample(k * step, (0.1, 0.2, 0.3)), compiled.sample(k * step,
                                                                            (0.1, 0.2, 0.3))
            assert repr(a) == repr(b)
    assert min(built, raised, copied) > 20, (built, raised, copied)


@pytest.mark.parametrize("name", ["helix-wind-paper", "helix-wind-enhanced"])
def test_wind_scenarios_in_process_are_bit_identical(name):
    """The wind scenarios' whole 40 s in-process runs (the gust at 20 s included): the plant,
    the H∞ law and the wind in C against all three in Python, every column."""
    from quadcosim.paper.inprocess import closed_loop_config
    from quadcosim.paper.project import load

    config = closed_loop_config(load(REPO / "scenarios" / "tracking" / f"{name}.toml"))
    assert config.wind is not None and config.stop_time == 40.0
    python, compiled = simulate(config, compiled=False), simulate(config, compiled=True)
    assert_same_run(python, compiled)
    assert np.abs(compiled["wind.wind_y"]).max() > 1.0  # the gust and the turbulence are in it


@pytest.mark.parametrize("case", ["scenario", "everything", "defaults"])
def test_the_native_fmus_one_call_initialisation_is_the_compiled_models(case):
    """qc_wind_init (seed, build, reset: what a native FMU calls) leaves the structure that
    CompiledWind builds, byte for byte, and samples the same."""
    params = CASES[case]
    model = kernels.CompiledWind(params, 1e-3)
    c, words = _structure(params, 1e-3), kernels._seed_words(params.seed)
    assert LIB.qc_wind_init(ctypes.addressof(c), ctypes.addressof(words), len(words)) == 0
    assert bytes(c) == bytes(model._c)
    out = (ctypes.c_double * 9)()
    velocity = (ctypes.c_double * 3)(0.3, -0.1, 0.05)
    for k in range(100):
        LIB.qc_wind_sample(ctypes.addressof(c), k * 1e-3, ctypes.addressof(velocity),
                           ctypes.addressof(out))
        got = model.sample(k * 1e-3, tuple(velocity))
        assert list(out) == [*got["force"], *got["wind"], *got["turbulence"]]
