"""Wind model against independent computations: the Dryden correlation functions and spectra
of MIL-F-8785C, scipy's matrix exponential and Lyapunov solver, a Welch estimate of a long
sampled record, the 1-cosine gust's integral, the drag formula written out."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from quadcosim.models.discretise import discrete_noise, expm, stationary_covariance
from quadcosim.models.parameters import ParameterError
from quadcosim.models.wind import (
    FEET,
    NOISE_INTENSITY,
    WindModel,
    WindParameters,
    drag_force,
    dryden_filter,
    dryden_psd,
    low_altitude_turbulence,
    one_minus_cosine_gust,
)

RNG = np.random.default_rng(8785)


def test_expm_matches_scipy():
    for _ in range(20):
        A = RNG.normal(0, 30, (3, 3))
        np.testing.assert_allclose(expm(A * 1e-2), scipy.linalg.expm(A * 1e-2), rtol=1e-12)
    A = np.array([[0, 1, 0], [-400, -40, 400], [0, 0, 0]]) * 0.2
    np.testing.assert_allclose(expm(A), scipy.linalg.expm(A), rtol=1e-10, atol=1e-14)


def test_noise_discretisation_equals_the_integral_and_the_lyapunov_solution():
    A, G, _ = dryden_filter("v", 1.3, 12.0, 2.5)
    h = 0.05
    phi, Q = discrete_noise(A, G, NOISE_INTENSITY, h)
    np.testing.assert_allclose(phi, scipy.linalg.expm(A * h), rtol=1e-12)
    taus = np.linspace(0.0, h, 2001)
    integrand = [scipy.linalg.expm(A * t) @ G @ G.T @ scipy.linalg.expm(A.T * t) for t in taus]
    expected = NOISE_INTENSITY * scipy.integrate.simpson(np.array(integrand), x=taus, axis=0)
    np.testing.assert_allclose(Q, expected, rtol=1e-9)
    P = stationary_covariance(A, G, NOISE_INTENSITY)
    np.testing.assert_allclose(P, scipy.linalg.solve_continuous_lyapunov(
        A, -NOISE_INTENSITY * G @ G.T), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("component", ["u", "v", "w"])
def test_filter_spectrum_is_the_dryden_psd(component):
    sigma, L, V = 0.8, 20.0, 3.0
    A, G, C = dryden_filter(component, sigma, L, V)
    omega = np.geomspace(1e-3, 1e2, 200)
    H = np.array([(C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, G))[0, 0]
                  for w in omega])
    # one-sided PSD of the output of a filter driven by noise of intensity π: π |H|² / π
    np.testing.assert_allclose(np.abs(H) ** 2, dryden_psd(component, sigma, L, V, omega),
                               rtol=1e-12)
    integral = scipy.integrate.quad(lambda w: dryden_psd(component, sigma, L, V, w), 0,
                                    np.inf)[0]
    assert integral == pytest.approx(sigma**2, rel=1e-8)


@pytest.mark.parametrize("component", ["u", "v", "w"])
def test_sampled_covariance_is_the_dryden_correlation_function(component):
    """C Φ^k P Cᵀ against MIL-F-8785C's correlations σ² e^(-ξ/L) and σ² (1 − ξ/2L) e^(-ξ/L)."""
    sigma, L, V, h = 1.1, 15.0, 2.0, 0.01
    model = WindModel(WindParameters(sigma=(sigma,) * 3, scale_length=(L,) * 3, airspeed=V), h)
    phi, _, S_P, C = model._filters["uvw".index(component)]
    P = S_P @ S_P.T
    for k in range(0, 3000, 37):
        xi = V * k * h
        expected = sigma**2 * math.exp(-xi / L) * (1.0 if component == "u" else 1 - xi / (2 * L))
        got = (C @ np.linalg.matrix_power(phi, k) @ P @ C.T)[0, 0]
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_long_record_has_the_dryden_variance_and_spectrum():
    """A 1.5·10⁵-sample record (h = 0.02 s, L/V = 0.5 s): variance and Welch spectrum."""
    sigma, L, V, h, n = (0.9, 0.6, 0.3), (1.0, 1.0, 1.0), 2.0, 0.02, 150_000
    model = WindModel(WindParameters(sigma=sigma, scale_length=L, airspeed=V, seed=3), h)
    record = np.array([model.sample(k * h, (0.0, 0.0, 0.0))["turbulence"] for k in range(n)])
    # standard error of a sample variance of a correlated record, n_eff ≈ n h / (2 L/V)
    n_eff = n * h / (2.0 * L[0] / V)
    for i, comp in enumerate("uvw"):
        assert record[:, i].var() == pytest.approx(sigma[i] ** 2,
                                                   rel=5.0 * math.sqrt(2.0 / n_eff))
        f, S = scipy.signal.welch(record[:, i], fs=1.0 / h, nperseg=4096)
        omega = 2 * np.pi * f
        band = (omega > 0.2) & (omega < 20.0)   # well below the Nyquist rate 157 rad/s
        ratio = (S[band] / (2 * np.pi)) / dryden_psd(comp, sigma[i], L[i], V, omega[band])
        # ~72 half-overlapping segments: each bin's ratio scatters by ~12 %, the median of the
        # ~260 bins of the band by ~1 %
        assert np.median(ratio) == pytest.approx(1.0, abs=0.05)
        assert np.std(ratio) < 0.2


def test_same_seed_same_wind_other_seed_other_wind_and_state_round_trip():
    params = WindParameters(mean=(1.0, 2.0, 0.0), sigma=(0.5, 0.5, 0.2), seed=42)
    a, b = WindModel(params, 1e-3), WindModel(params, 1e-3)
    wa = [a.sample(k * 1e-3, (0.1, 0.0, 0.0))["wind"] for k in range(300)]
    assert wa == [b.sample(k * 1e-3, (0.1, 0.0, 0.0))["wind"] for k in range(300)]
    other = WindModel(WindParameters(mean=(1.0, 2.0, 0.0), sigma=(0.5, 0.5, 0.2), seed=43),
                      1e-3)
    assert wa != [other.sample(k * 1e-3, (0.1, 0.0, 0.0))["wind"] for k in range(300)]
    saved = a.get_state()
    first = [a.sample(0.3 + k * 1e-3, (0.0, 0.0, 0.0))["force"] for k in range(50)]
    a.set_state(saved)
    assert first == [a.sample(0.3 + k * 1e-3, (0.0, 0.0, 0.0))["force"] for k in range(50)]
    a.reset()
    assert [a.sample(k * 1e-3, (0.1, 0.0, 0.0))["wind"] for k in range(300)] == wa


def test_turbulence_u_lies_along_the_horizontal_mean_wind():
    params = WindParameters(mean=(0.0, -3.0, 0.0), sigma=(1.0, 0.0, 0.0), seed=5)
    model = WindModel(params, 0.01)
    for k in range(200):
        sample = model.sample(k * 0.01, (0.0, 0.0, 0.0))
        u = sample["turbulence"][0]
        np.testing.assert_allclose(sample["wind"], (0.0, -3.0 - u, 0.0), atol=1e-15)


def test_one_minus_cosine_gust_shape():
    start, duration, peak = 2.0, 1.5, 3.0
    assert one_minus_cosine_gust(start + duration / 2, start, duration, peak) == \
        pytest.approx(peak)
    assert one_minus_cosine_gust(start - 1e-9, start, duration, peak) == 0.0
    assert one_minus_cosine_gust(start + duration + 1e-9, start, duration, peak) == 0.0
    area = scipy.integrate.quad(lambda t: one_minus_cosine_gust(t, start, duration, peak),
                                0, 10, points=[start, start + duration])[0]
    assert area == pytest.approx(peak * duration / 2)   # the mean of 1 − cos is 1


def test_drag_force_formula():
    air, rho, area, lin = (3.0, -4.0, 1.0), 1.2, (0.04, 0.05, 0.06), (0.1, 0.2, 0.3)
    speed = math.sqrt(26.0)
    expected = [lin[i] * air[i] + 0.5 * rho * area[i] * speed * air[i] for i in range(3)]
    assert drag_force(air, rho, area, lin) == pytest.approx(expected, rel=1e-15)


def test_mean_wind_alone_gives_the_steady_drag_on_a_vehicle_at_rest():
    params = WindParameters(mean=(2.0, 0.0, 0.0))
    force = WindModel(params, 1e-3).sample(0.0, (0.0, 0.0, 0.0))["force"]
    assert force == pytest.approx((0.5 * 1.225 * 0.04 * 4.0, 0.0, 0.0))


def test_low_altitude_model_is_isotropic_at_1000_ft_and_floors_at_10_ft():
    iso = low_altitude_turbulence(1000 * FEET, 15.0)
    assert iso["scale_length"] == pytest.approx((1000 * FEET,) * 3)
    assert iso["sigma"] == pytest.approx((1.5, 1.5, 1.5))
    assert low_altitude_turbulence(0.5, 10.0) == low_altitude_turbulence(10 * FEET, 10.0)
    h = 100.0  # ft, by hand
    got = low_altitude_turbulence(h * FEET, 10.0)
    assert got["scale_length"][0] == pytest.approx(100 / 0.2593**1.2 * FEET)
    assert got["sigma"][0] == pytest.approx(1.0 / 0.2593**0.4)
    with pytest.raises(ParameterError, match="altitude"):
        low_altitude_turbulence(-1.0, 5.0)


@pytest.mark.parametrize("field,value,name", [
    ("sigma", (-1.0, 0.0, 0.0), "sigma_u"), ("scale_length", (1.0, 0.0, 1.0), "scale_length_v"),
    ("airspeed", 0.0, "turbulence_airspeed"), ("seed", -1, "seed"),
    ("gust_duration", 0.0, "gust_duration"), ("drag_area", (0.0, 0.0, -0.1), "drag_area_z"),
    ("mean", (math.inf, 0.0, 0.0), "mean_wind_x"),
])
def test_bad_parameters_name_the_fmu_parameter(field, value, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        WindModel(WindParameters(**{field: value}), 1e-3)
