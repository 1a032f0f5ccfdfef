"""Reference trajectories: derivatives against finite differences, way-point spline, CSV."""

import numpy as np
import pytest

from quadcosim.models.parameters import ParameterError
from quadcosim.models.trajectories import Circle, FigureEight, Helix, Hover, Waypoints

WAYPOINTS = Waypoints([0.0, 2.0, 5.0, 6.0, 10.0],
                      [[0, 0, 0.5], [1, 0, 1], [1, 2, 1.5], [0, 2, 1], [0, 0, 1]],
                      [0.0, 0.5, 1.0, 1.0, 0.0])
TRAJECTORIES = [Helix(), Hover(1, 2, 3, 0.4), Circle(0.8, 0.7, 1.0, -1.0, 2.0),
                FigureEight(1.5, 0.4, 1.2), WAYPOINTS]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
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
