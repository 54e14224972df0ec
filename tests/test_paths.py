"""Fixtures, user CSV paths and their error messages."""

import numpy as np
import pytest

from paths import FIXTURES, PathError, get_fixture, load_path, read_path_csv, write_path_csv


@pytest.mark.parametrize("name", list(FIXTURES))
def test_fixture_derivatives_and_endpoints(name, robot):
    path = load_path(fixture=name, robot=robot)  # reachability checked
    s = np.linspace(0.01, 0.99, 97)
    s = s[np.all(np.abs(s[:, None] - np.array(path.breakpoints or [2.0])) > 1e-5, axis=1)]
    p, dp, ddp = path.evaluate(s)
    h = 1e-6
    np.testing.assert_allclose((path(s + h) - path(s - h)) / (2 * h), dp, atol=1e-7)
    np.testing.assert_allclose((path.evaluate(s + h)[1] - path.evaluate(s - h)[1]) / (2 * h), ddp,
                               atol=1e-5 * max(1.0, np.abs(ddp).max()))


def test_fixture_geometry():
    np.testing.assert_allclose(get_fixture("line")([0, 1]), [[-0.10, -0.05, -0.40],
                                                           [0.10, 0.08, -0.33]])
    arch = get_fixture("arch")
    assert arch([0.5])[0, 2] == pytest.approx(-0.34)
    spring = get_fixture("spring")
    np.testing.assert_allclose(spring([0, 1]), [[0.05, 0, -0.38], [0.05, 0, -0.32]], atol=1e-12)
    adept = get_fixture("adept")
    np.testing.assert_allclose(adept([0, 1]), [[-0.1525, 0, -0.40], [0.1525, 0, -0.40]],
                               atol=1e-12)
    assert adept([0.5])[0, 2] == pytest.approx(-0.375)
    # 2 x 15 mm + 2 quarter circles of 10 mm + 285 mm, s proportional to arc length
    assert adept.length() == pytest.approx(0.030 + np.pi * 0.010 + 0.285, rel=1e-5)
    speed = np.linalg.norm(adept.evaluate(np.linspace(0, 1, 301))[1], axis=1)
    np.testing.assert_allclose(speed, adept.length(), rtol=1e-4)


def _csv(tmp_path, text, name="p.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_csv_path_round_trip(tmp_path, robot):
    pts = np.array([[-0.1, 0, -0.40], [-0.05, 0.02, -0.36], [0.05, 0.02, -0.36], [0.1, 0, -0.4]])
    f = tmp_path / "user.csv"
    write_path_csv(f, pts)
    path = load_path(csv=str(f), robot=robot)
    np.testing.assert_allclose(path(path.knots), pts, atol=1e-9)
    # C2: second derivative continuous across an interior knot
    k = path.knots[1]
    assert np.allclose(path.evaluate([k - 1e-7])[2], path.evaluate([k + 1e-7])[2], atol=1e-4)


def test_csv_with_s_column(tmp_path):
    f = _csv(tmp_path, "x,y,z,s\n0,0,-0.4,0\n0.01,0,-0.4,2\n0.02,0,-0.4,3\n0.03,0,-0.4,4\n")
    path = read_path_csv(f)
    np.testing.assert_allclose(path.knots, [0, 0.5, 0.75, 1.0])


@pytest.mark.parametrize("text, needle", [
    ("x,y\n0,0\n1,1\n2,2\n3,3\n", "line 1: header 'x,y' lacks column(s) z"),
    ("x,y,z\n0,0,-0.4\n0.01,abc,-0.4\n0.02,0,-0.4\n0.03,0,-0.4\n", "line 3: column y is not a number"),
    ("x,y,z\n0,0,-0.4\n0.01,0,nan\n0.02,0,-0.4\n0.03,0,-0.4\n", "line 3: column z is nan"),
    ("x,y,z\n0,0,-0.4\n0.01,0,-0.4\n0.02,0,-0.4\n", "3 data row(s); a path needs at least 4"),
    ("x,y,z\n0,0,-0.4\n0.01,0,-0.4\n0.01,0,-0.4\n0.03,0,-0.4\n", "line 4: point repeats"),
    ("x,y,z\n0,0,-0.4\n0.01,0\n0.02,0,-0.4\n0.03,0,-0.4\n", "line 3: missing value for column z"),
])
def test_csv_errors_name_the_line(tmp_path, text, needle):
    with pytest.raises(PathError) as e:
        load_path(csv=str(_csv(tmp_path, text)))
    assert needle in str(e.value)


def test_unreachable_csv_row_is_named(tmp_path, robot):
    f = _csv(tmp_path, "x,y,z\n0,0,-0.40\n0.01,0,-0.40\n0.02,0,-0.75\n0.03,0,-0.40\n")
    with pytest.raises(PathError) as e:
        load_path(csv=str(f), robot=robot)
    assert "line 4" in str(e.value) and "-0.7500" in str(e.value) and "unreachable" in str(e.value)


def test_unknown_fixture_lists_valid_names():
    with pytest.raises(PathError) as e:
        get_fixture("zigzag")
    assert "line, arch, spring, adept" in str(e.value)
