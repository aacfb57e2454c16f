"""The description parser and the "abstraction never lies" checker."""

from __future__ import annotations

import numpy as np
import pytest

from t2r_core.abstraction import AbstractionError, check_view, parse_description

DESC = '''\
# free comment
class Link:
    self.position : np.ndarray[(3,)]  # xyz (m)
    self.angle : float  # rad
class Env:
    """The root."""
    self.link : Link  # the link
    self.links : list[Link]
    self.points : np.ndarray[(N, 3)]  # a point cloud
    self.count : int
    self.ok : bool
    def distance_to(self, p: np.ndarray) -> float:  # m
'''


class Obj:
    pass


def good_view():
    link = Obj()
    link.position, link.angle = np.zeros(3), np.float64(0.5)
    v = Obj()
    v.link, v.links, v.points, v.count, v.ok = link, [link, link], np.zeros((7, 3)), 2, np.bool_(True)
    v.distance_to = lambda p: 0.0
    return v


def test_parse_classes_members_and_root():
    a = parse_description(DESC)
    assert a.root == "Env"
    assert list(a.classes) == ["Link", "Env"]
    assert a.classes["Link"].attrs["position"].shape == (3,)
    assert a.classes["Env"].attrs["points"].shape == ("N", 3)
    assert a.classes["Env"].methods["distance_to"].returns == "float"
    assert a.classes_with("angle") == ["Link"]
    assert "self.link.angle" in a.reachable()


def test_a_matching_view_has_no_problems():
    assert check_view(DESC, good_view()) == []


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda v: delattr(v, "count"), "self.count: missing"),
        (lambda v: setattr(v.link, "position", np.zeros(4)), "self.link.position: declared shape (3,), got (4,)"),
        (lambda v: setattr(v, "points", np.zeros((7, 2))), "self.points: declared shape"),
        (lambda v: setattr(v, "count", 2.5), "self.count: declared int"),
        (lambda v: setattr(v.link, "angle", "x"), "self.link.angle: declared float"),
        (lambda v: setattr(v, "distance_to", 3), "non-callable"),
        (lambda v: setattr(v, "links", [Obj()]), "self.links[0].position: missing"),
    ],
)
def test_lies_are_reported(mutate, needle):
    v = good_view()
    mutate(v)
    problems = check_view(DESC, v)
    assert any(needle in p for p in problems), problems


def test_bad_descriptions_are_errors():
    with pytest.raises(AbstractionError, match="line 2"):
        parse_description("class A:\n    self.x = 3\n")
    with pytest.raises(AbstractionError, match="no class"):
        parse_description("# nothing\n")


def test_example_plugin_does_not_lie(with_example_plugin):
    task, fam = with_example_plugin.task("pendulum/swing-up")
    env = fam.make_env(task, seed=0)
    view = fam.view(env)
    assert check_view(fam.describe(task), view) == []
    env.step(env.action_space.sample())
    assert check_view(fam.describe(task), view) == []
    assert abs(view.pendulum.angle) <= np.pi
