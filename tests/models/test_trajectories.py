"""Reference trajectories: derivatives against finite differences, way-point spline, CSV."""

import numpy as np
import pytest

from quadcosim.models.parameters import ParameterError
from quadcosim.models.trajectories import FigureEight, Helix, Hover, Waypoints, circle

WAYPOINTS = Waypoints([0.0, 2.0, 5.0, 6.0, 10.0],
                      [[0, 0, 0.5], [1, 0, 1], [1, 2, 1.5], [0, 2, 1], [0, 0, 1]],
                      [0.0, 0.5, 1.0, 1.0, 0.0])
TRAJECTORIES = [Helix(), Hover(1, 2, 3, 0.4), circle(0.8, 0.7, 1.0, -1.0, 2.0, 0.5),
                Helix(0.3, -0.8, 0.5, -0.2, 1.0, 1.0, -2.0), FigureEight(1.5, 0.4, 1.2, 0, 1, 2),
                WAYPOINTS]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=range(len(TRAJECTORIES)))
def test_derivatives_match_finite_differences(traj):
    eps = 1e-5
    for t in np.linspace(0.13, 9.7, 37):
        pm, p0, pp = (traj.evaluate(t + d) for d in (-eps, 0.0, eps))
        np.testing.assert_allclose(p0.velocity,
                                   (np.array(pp.position) - pm.position) / (2 * eps), atol=1e-7)
        np.testing.assert_allclose(p0.acceleration,
                                   (np.array(pp.velocity) - pm.velocity) / (2 * eps), atol=1e-6)


def test_paper_helix_values():
    p = Helix().evaluate(2.0)
    np.testing.assert_allclose(p.position, (0.5 * np.cos(1.0), 0.5 * np.sin(1.0), 1.2))
    assert p.yaw == pytest.approx(np.pi / 3)


def test_waypoints_pass_through_points_start_and_end_at_rest():
    for t, pos in zip(WAYPOINTS.times, WAYPOINTS.positions):
        np.testing.assert_allclose(WAYPOINTS.evaluate(t).position, pos, atol=1e-12)
    for t in (0.0 + 1e-9, 10.0 - 1e-9):
        np.testing.assert_allclose(WAYPOINTS.evaluate(t).velocity, 0.0, atol=1e-6)
    assert WAYPOINTS.evaluate(12.0).position == (0.0, 0.0, 1.0)
    assert WAYPOINTS.evaluate(5.5).yaw == pytest.approx(1.0)


def test_waypoint_acceleration_is_continuous_at_knots():
    for t in WAYPOINTS.times[1:-1]:
        np.testing.assert_allclose(WAYPOINTS.evaluate(t - 1e-9).acceleration,
                                   WAYPOINTS.evaluate(t + 1e-9).acceleration, atol=1e-6)


def test_csv_parsing_and_errors_name_the_line():
    text = "# a path\nt,x,y,z,yaw\n0,0,0,1,0\n1,1,0,1,0.5\n3,1,1,1,0.5\n"
    w = Waypoints.from_csv_text(text, "path.csv")
    assert w.evaluate(1.0).position == pytest.approx((1.0, 0.0, 1.0))
    with pytest.raises(ParameterError, match=r"^path.csv:4: expected 5 numbers, got 4$"):
        Waypoints.from_csv_text("t,x,y,z,yaw\n0,0,0,1,0\n\n1,1,0,1\n", "path.csv")
    with pytest.raises(ParameterError, match=r"^path.csv:3: not a number"):
        Waypoints.from_csv_text("t,x,y,z\n0,0,0,1\n1,a,0,1\n", "path.csv")
    with pytest.raises(ParameterError, match=r"^path.csv:1: expected the header"):
        Waypoints.from_csv_text("time,x,y,z\n0,0,0,1\n", "path.csv")
    with pytest.raises(ParameterError, match=r"increase strictly \(row 2"):
        Waypoints.from_csv_text("t,x,y,z\n1,0,0,1\n1,1,0,1\n", "path.csv")


def test_spec_builds_every_kind_and_rejects_unknown():
    from quadcosim.models.trajectories import TRAJECTORY_KINDS, TrajectorySpec

    csv = "t,x,y,z\n0,0,0,1\n2,1,1,1\n"
    for kind in TRAJECTORY_KINDS:
        traj = TrajectorySpec(kind=kind, waypoints_csv=csv).build()
        assert len(traj.evaluate(1.0).position) == 3
    assert TrajectorySpec().build() == Helix()
    with pytest.raises(ParameterError, match="'trajectory' must be one of"):
        TrajectorySpec(kind="spiral").build()
    with pytest.raises(ParameterError, match="traj_radius"):
        TrajectorySpec(radius=float("nan")).build()
