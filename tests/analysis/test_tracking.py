"""The tables of docs/tracking.md: their measurements against independent computations, and
the committed document against fresh runs (one case of each table)."""

import math

import numpy as np
import pytest

from quadcosim.analysis import tracking
from quadcosim.models.parameters import RotorLimits
from quadcosim.models.rigid_body import euler_rate_matrix

RNG = np.random.default_rng(13)


def test_commanded_rotor_thrusts_produce_the_commanded_wrench():
    """Σf = U1 and, with the body moments τ_b solving W(η)ᵀ τ_b = τ_η (eq. 4's W, by numpy),
    l (f2 − f4) = τ_bx, l (f3 − f1) = τ_by, k (f1 − f2 + f3 − f4) = τ_bz."""
    n, l, limits = 50, 0.21, RotorLimits()
    columns = {"mpc.U1": RNG.uniform(3, 12, n), "plant.phi": RNG.uniform(-0.5, 0.5, n),
               "plant.theta": RNG.uniform(-0.5, 0.5, n)}
    for a in ("phi", "theta", "psi"):
        columns[f"hinf.tau_{a}"] = RNG.normal(0, 0.2, n)
    thrusts = tracking.commanded_rotor_thrusts(np.arange(n), columns, l, limits)
    for k in range(n):
        f1, f2, f3, f4 = thrusts[k]
        W = np.array(euler_rate_matrix(columns["plant.phi"][k], columns["plant.theta"][k]))
        tau_b = np.linalg.solve(W.T, [columns[f"hinf.tau_{a}"][k] for a in ("phi", "theta",
                                                                            "psi")])
        np.testing.assert_allclose([f1 + f2 + f3 + f4, l * (f2 - f4), l * (f3 - f1),
                                    limits.yaw_coefficient * (f1 - f2 + f3 - f4)],
                                   [columns["mpc.U1"][k], *tau_b], rtol=1e-10, atol=1e-12)


def test_run_figures_of_a_hover_and_of_a_saturating_yaw_moment():
    n = 101
    hover = {"mpc.U1": np.full(n, 0.74 * 9.81), "plant.phi": np.zeros(n),
             "plant.theta": np.full(n, 0.1), "hinf.tau_phi": np.zeros(n),
             "hinf.tau_theta": np.zeros(n), "hinf.tau_psi": np.zeros(n)}
    figures = tracking.run_figures(np.linspace(0, 1, n), hover, None, 0.21, RotorLimits())
    assert not figures["limit_hit"] and figures["saturated_fraction"] == 0.0
    assert figures["tilt_max_deg"] == pytest.approx(math.degrees(0.1))
    assert figures["rotor_needed_N"] == pytest.approx([0.74 * 9.81 / 4] * 2)
    yaw = dict(hover, **{"hinf.tau_psi": np.where(np.arange(n) >= 50, 0.2, 0.0)})
    figures = tracking.run_figures(np.linspace(0, 1, n), yaw, None, 0.21, RotorLimits())
    # 0.2 N·m of yaw needs ±0.2/(4 k) = ±3.1 N on top of 1.8 N: beyond 0–4 N from t = 0.5 s
    assert figures["limit_hit"]
    assert figures["saturated_fraction"] == pytest.approx(11 / 21)   # every 5th row measured
    flipped = dict(yaw, **{"plant.phi": np.where(np.arange(n) >= 40, 1.2, 0.0)})
    lost = tracking.run_figures(np.linspace(0, 1, n), flipped, None, 0.21, RotorLimits())
    assert lost["lost_at_s"] == pytest.approx(0.4) and not lost["limit_hit"]  # before 0.4 s
    failed = tracking.run_figures(np.linspace(0, 1, n), yaw, None, 0.21, RotorLimits(),
                                  failed_at=0.3)
    assert failed["lost_at_s"] == 0.3 and failed["rmse_m"] is None


def test_render_replaces_the_given_blocks_and_keeps_the_others():
    text = ("a\n<!-- BEGIN GENERATED x -->\nold x\n<!-- END GENERATED x -->\n"
            "<!-- BEGIN GENERATED y -->\nold y\n<!-- END GENERATED y -->\n")
    out = tracking.render(text, {"x": "new x\n"})
    assert "new x\n<!-- END GENERATED x -->" in out and "old y" in out and "old x" not in out


def test_the_committed_tables_are_current():
    """One case of each table, co-simulated (or run in-process for the design study) now,
    rendered as the generator renders it, must be in docs/tracking.md as committed."""
    doc = tracking.DOC.read_text(encoding="utf-8")
    label, paper, enhanced = next(c for c in tracking.TRACKING_CASES if "step" in c[0])
    rows = tracking.tracking_table([(label, tracking.run_case(paper)["figures"],
                                     tracking.run_case(enhanced)["figures"])])
    for line in rows.splitlines()[2:]:
        assert line in doc
    scenario, what = next(c for c in tracking.LIMIT_CASES if "paper-rotor" in c[0])
    row = tracking.limits_table([(scenario, what, tracking.run_case(scenario)["figures"])])
    assert row.splitlines()[2] in doc
    design = tracking.design_table(tracking.design_study(tracking.DESIGN_VARIANTS[:1]))
    assert design.splitlines()[2] in doc
