"""Scenarios: the built-ins load and round-trip, the paper's numbers, and input errors."""

from __future__ import annotations

import dataclasses
import importlib.util
import math

import pytest
import tomli_w

from ua_env import (
    Arm,
    Circle,
    Controller,
    Limits,
    Motion,
    Polygon,
    Scenario,
    ScenarioError,
    Segment,
    VirtualSpringDamper,
    builtin_scenarios,
    load_scenario,
    save_scenario,
)

BUILTINS = builtin_scenarios()


def test_builtin_list():
    assert "paper" in BUILTINS
    assert BUILTINS == sorted(BUILTINS)
    assert len(BUILTINS) == len(set(BUILTINS)) >= 2


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_loads_and_round_trips(name, tmp_path):
    scenario = load_scenario(name)
    assert isinstance(scenario, Scenario)
    assert scenario.name == name
    path = save_scenario(scenario, tmp_path / f"{name}.toml")
    again = load_scenario(path)
    assert again == scenario
    assert hash(again) == hash(scenario)
    # loading by str path works too, and a Scenario passes through unchanged
    assert load_scenario(str(path)) == scenario
    assert load_scenario(scenario) is scenario
    # the dict form round-trips as well
    assert Scenario.from_dict(scenario.to_dict()) == scenario
    # the time grid is whole
    assert scenario.n_steps * scenario.time_step == pytest.approx(scenario.horizon)
    assert scenario.n_intervals * scenario.steps_per_interval == scenario.n_steps


def test_variant_round_trips(tmp_path):
    """A scenario using every optional feature survives the file."""
    paper = load_scenario("paper")
    variant = dataclasses.replace(
        paper,
        name="variant",
        description="with a moving polygon and a capsule",
        obstacles=(
            Circle(
                center=(0.5, 0.55), radius=0.06, motion=Motion("linear", velocity=(0.01, -0.02))
            ),
            Polygon(vertices=((0.2, 0.7), (0.3, 0.7), (0.3, 0.8))),
            Segment(
                a=(-0.55, 0.2),
                b=(-0.45, 0.35),
                radius=0.02,
                motion=Motion("periodic", amplitude=(0.05, 0.0), frequency=0.2, phase=0.5),
            ),
        ),
        controller=dataclasses.replace(paper.controller, nominal="quintic", nominal_duration=5.0),
        vsdm=dataclasses.replace(paper.vsdm, model="paper"),
        limits=Limits(max_speed=40.0, max_angle_error=5.0, sensing_range=0.5),
        arm=dataclasses.replace(paper.arm, inertias=(0.001, 0.002, 0.003), passive=(0,)),
    )
    path = save_scenario(variant, tmp_path / "variant.toml")
    assert load_scenario(path) == variant


def test_paper_scenario_matches_design_section_4():
    s = load_scenario("paper")
    arm = s.arm
    assert arm.n_joints == 3
    assert arm.masses == (0.3, 0.3, 0.3)
    assert arm.lengths == (0.3, 0.3, 0.3)
    assert arm.com == (0.15, 0.15, 0.15)
    for inertia in arm.inertias:
        assert inertia == pytest.approx(0.3 * 0.3**2 / 12, rel=1e-12)
    assert arm.passive == (2,)  # the paper's joint 3
    assert arm.active == (0, 1)

    assert len(s.obstacles) == 1
    obstacle = s.obstacles[0]
    assert isinstance(obstacle, Circle)
    assert obstacle.center == (0.5, 0.55)
    assert obstacle.radius == 0.06
    assert obstacle.motion.is_static

    assert s.vsdm.danger_distance == 0.10
    assert s.vsdm.stiffness == 0.3
    assert s.vsdm.damping == 0.2
    assert s.vsdm.model == "jacobian"

    assert s.controller.kv == (2.0, 4.0, 4.0)
    assert s.controller.kp == (6.0, 8.0, 15.0)
    assert s.controller.nominal == "setpoint"

    assert s.start == (0.0,) * 6
    assert s.goal == (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    assert s.weights == (1e4, 1e4, 1e4, 100.0, 100.0, 100.0)

    assert s.horizon == 10.0
    assert s.time_step == 0.01
    assert s.n_steps == 1000
    assert s.switch_interval == 0.5
    assert s.steps_per_interval == 50
    assert s.n_intervals == 20
    assert not s.has_moving_obstacles


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------


def paper_dict():
    return load_scenario("paper").to_dict()


def write(tmp_path, data):
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def edit(section=None, **changes):
    """A function that applies ``changes`` to the paper dict (inside ``section`` if given)."""

    def apply(data):
        target = data if section is None else data[section]
        for key, value in changes.items():
            if value is DELETE:
                del target[key]
            else:
                target[key] = value
        return data

    return apply


DELETE = object()

BAD_FILES = {
    "unknown top-level key": (edit(horizn=10.0), r"horizn"),
    "mistyped arm key": (edit("arm", mass=[0.3, 0.3, 0.3]), r"mass.*\[arm\]"),
    "mistyped vsdm key": (edit("vsdm", danger_distanse=0.1), r"danger_distanse.*\[vsdm\]"),
    "mistyped controller key": (edit("controller", kd=[1.0, 1.0, 1.0]), r"kd.*\[controller\]"),
    "mistyped limits key": (edit("limits", max_sped=3.0), r"max_sped.*\[limits\]"),
    "zero mass": (edit("arm", masses=[0.3, 0.0, 0.3]), r"arm\.masses\[1\].*positive"),
    "negative mass": (edit("arm", masses=[-0.3, 0.3, 0.3]), r"arm\.masses\[0\].*positive"),
    "zero length": (edit("arm", lengths=[0.3, 0.3, 0.0]), r"arm\.lengths\[2\].*positive"),
    "negative length": (edit("arm", lengths=[0.3, -0.3, 0.3]), r"arm\.lengths\[1\].*positive"),
    "com beyond link": (edit("arm", com=[0.15, 0.31, 0.15]), r"arm\.com\[1\]"),
    "negative com": (edit("arm", com=[-0.01, 0.15, 0.15]), r"arm\.com\[0\]"),
    "negative inertia": (edit("arm", inertias=[0.1, -0.1, 0.1]), r"arm\.inertias\[1\]"),
    "wrong number of lengths": (edit("arm", lengths=[0.3, 0.3]), r"arm\.lengths.*3 entries"),
    "negative kv": (edit("controller", kv=[2.0, -4.0, 4.0]), r"controller\.kv\[1\]"),
    "zero kp": (edit("controller", kp=[6.0, 8.0, 0.0]), r"controller\.kp\[2\]"),
    "gain count": (edit("controller", kv=[2.0, 4.0], kp=[6.0, 8.0]), r"controller\.kv"),
    "negative stiffness": (edit("vsdm", stiffness=-0.3), r"vsdm\.stiffness"),
    "zero danger distance": (edit("vsdm", danger_distance=0.0), r"vsdm\.danger_distance"),
    "unknown force model": (edit("vsdm", model="springy"), r"vsdm\.model"),
    "unknown nominal": (edit("controller", nominal="cubic"), r"controller\.nominal"),
    "singularity limit below 1": (edit("controller", singularity_limit=0.5), r"singularity_limit"),
    "passive index out of range": (edit("arm", passive=[3]), r"arm\.passive index 3"),
    "negative passive index": (edit("arm", passive=[-1]), r"arm\.passive index -1"),
    "passive listed twice": (edit("arm", passive=[2, 2]), r"arm\.passive.*twice"),
    "passive not a list": (edit("arm", passive=2), r"arm\.passive must be a list"),
    "passive as string": (edit("arm", passive="2"), r"arm\.passive must be a list"),
    "inertias not a list": (edit("arm", inertias=0.1), r"arm\.inertias"),
    "no passive joint": (edit("arm", passive=[]), r"arm\.passive is empty"),
    "all joints passive": (edit("arm", passive=[0, 1, 2]), r"arm\.passive.*every joint"),
    "horizon not a multiple of the step": (edit(horizon=10.005), r"horizon / time_step"),
    "interval not a multiple of the step": (edit(switch_interval=0.255), r"switch_interval"),
    "horizon not a multiple of the interval": (edit(switch_interval=0.3), r"horizon / switch"),
    "negative time step": (edit(time_step=-0.01), r"time_step"),
    "short start": (edit(start=[0.0] * 5), r"start must have 6 entries"),
    "long goal": (edit(goal=[1.0] * 7), r"goal must have 6 entries"),
    "short weights": (edit(weights=[1.0] * 3), r"weights must have 6 entries"),
    "negative weight": (edit(weights=[1.0, 1.0, -1.0, 1.0, 1.0, 1.0]), r"weights\[2\]"),
    "non-numeric start": (edit(start=["a"] * 6), r"start must hold numbers"),
    "missing goal": (edit(goal=DELETE), r"goal"),
    "missing arm masses": (edit("arm", masses=DELETE), r"masses"),
    "non-convex polygon": (
        edit(
            obstacles=[
                {
                    "shape": "polygon",
                    "vertices": [[-0.6, 0.6], [-0.2, 0.6], [-0.4, 0.65], [-0.4, 0.9]],
                }
            ]
        ),
        r"polygon is not strictly convex",
    ),
    "degenerate polygon": (
        edit(obstacles=[{"shape": "polygon", "vertices": [[-0.6, 0.6], [-0.5, 0.6], [-0.4, 0.6]]}]),
        r"polygon",
    ),
    "vertices not a list": (
        edit(obstacles=[{"shape": "polygon", "vertices": 3}]),
        r"obstacles\[0\]\.vertices must be a list",
    ),
    "vertex not a point": (
        edit(obstacles=[{"shape": "polygon", "vertices": [1, 2, 3]}]),
        r"polygon\.vertices\[0\]",
    ),
    "unknown shape": (
        edit(obstacles=[{"shape": "triangle", "center": [0.5, 0.55]}]),
        r"obstacles\[0\]\.shape.*'triangle'",
    ),
    "mistyped obstacle key": (
        edit(obstacles=[{"shape": "circle", "centre": [0.5, 0.55], "radius": 0.06}]),
        r"centre.*obstacles\[0\]",
    ),
    "negative radius": (
        edit(obstacles=[{"shape": "circle", "center": [0.5, 0.55], "radius": -0.06}]),
        r"circle\.radius",
    ),
    "unknown motion kind": (
        edit(
            obstacles=[
                {
                    "shape": "circle",
                    "center": [0.5, 0.55],
                    "radius": 0.06,
                    "motion": {"kind": "spin"},
                }
            ]
        ),
        r"motion\.kind",
    ),
    "mistyped motion key": (
        edit(
            obstacles=[
                {
                    "shape": "circle",
                    "center": [0.5, 0.55],
                    "radius": 0.06,
                    "motion": {"kind": "linear", "velocty": [0.1, 0.0]},
                }
            ]
        ),
        r"velocty",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_scenario_file_raises_naming_the_problem(case, tmp_path):
    change, message = BAD_FILES[case]
    path = write(tmp_path, change(paper_dict()))
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


def test_paper_dict_itself_is_valid(tmp_path):
    """The base the bad cases edit loads fine (so each error is due to its edit)."""
    assert load_scenario(write(tmp_path, paper_dict())) == load_scenario("paper")


def test_unknown_scenario_name():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'no-such-scenario'"):
        load_scenario("no-such-scenario")


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        load_scenario("/nonexistent/dir/missing.toml")


def test_load_scenario_rejects_other_types():
    with pytest.raises(TypeError):
        load_scenario(42)


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[arm\nmasses = [0.3,\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(path)


def test_scenario_error_is_value_error():
    assert issubclass(ScenarioError, ValueError)


def test_dataclass_construction_validates():
    paper = load_scenario("paper")
    with pytest.raises(ScenarioError, match=r"arm\.masses\[1\]"):
        Arm(masses=(0.3, 0.0), lengths=(0.3, 0.3), com=(0.1, 0.1), passive=(1,))
    with pytest.raises(ScenarioError, match=r"controller\.kp\[0\]"):
        Controller(kv=(1.0, 1.0), kp=(-1.0, 1.0))
    with pytest.raises(ScenarioError, match=r"vsdm\.damping"):
        VirtualSpringDamper(damping=-1.0)
    with pytest.raises(ScenarioError, match=r"limits\.max_speed"):
        Limits(max_speed=0.0)
    with pytest.raises(ScenarioError, match=r"segment\.a and segment\.b coincide"):
        Segment(a=(1.0, 1.0), b=(1.0, 1.0))
    with pytest.raises(ScenarioError, match=r"motion\.frequency"):
        Motion("periodic", amplitude=(0.1, 0.0), frequency=0.0)
    with pytest.raises(ScenarioError, match=r"controller\.kv has 2 gains for a 3-joint arm"):
        dataclasses.replace(paper, controller=Controller(kv=(1.0, 1.0), kp=(1.0, 1.0)))
    with pytest.raises(ScenarioError, match=r"obstacles\[0\]"):
        dataclasses.replace(paper, obstacles=("circle",))
    with pytest.raises(ScenarioError, match=r"start must have 6 entries"):
        dataclasses.replace(paper, start=(0.0,) * 4)
    with pytest.raises(ScenarioError, match=r"must be finite"):
        dataclasses.replace(paper, goal=(math.nan, 1.0, 1.0, 0.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match=r"nominal_duration"):
        dataclasses.replace(
            paper, controller=dataclasses.replace(paper.controller, nominal_duration=11.0)
        )


def test_polygon_clockwise_is_reversed():
    clockwise = Polygon(vertices=((0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)))
    counter = Polygon(vertices=((1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)))
    assert clockwise.vertices == counter.vertices


# ---------------------------------------------------------------------------------------
# Geometry: base, start and goal must be clear of the obstacles (ua_env.scenarios.scene)
# ---------------------------------------------------------------------------------------

needs_scene = pytest.mark.skipif(
    importlib.util.find_spec("ua_env.scenarios.scene") is None,
    reason="ua_env.scenarios.scene not available",
)


@needs_scene
@pytest.mark.parametrize(
    ("obstacle", "message"),
    [
        (Circle(center=(0.0, 0.0), radius=0.05), r"base"),
        (Circle(center=(0.02, -0.05), radius=0.1), r"base"),
        (Circle(center=(0.45, 0.0), radius=0.03), r"start"),  # the straight arm along +x
        # the goal q = (1, 1, 1): joint 1 at 0.3 (cos 1, sin 1)
        (Circle(center=(0.3 * math.cos(1.0), 0.3 * math.sin(1.0)), radius=0.03), r"goal"),
        (Segment(a=(0.6, -0.1), b=(0.6, 0.1)), r"start"),
    ],
)
def test_geometry_check(obstacle, message):
    paper = load_scenario("paper")
    with pytest.raises(ScenarioError, match=message):
        dataclasses.replace(paper, obstacles=(obstacle,))


@needs_scene
def test_geometry_check_moving_obstacle_reaching_base():
    paper = load_scenario("paper")
    # Starts clear, sweeps over the origin after 5 s.
    moving = Circle(center=(-0.5, -0.2), radius=0.05, motion=Motion("linear", velocity=(0.1, 0.04)))
    with pytest.raises(ScenarioError, match=r"base"):
        dataclasses.replace(paper, obstacles=(moving,))


def test_obstacles_may_be_empty():
    paper = load_scenario("paper")
    empty = dataclasses.replace(paper, obstacles=())
    assert empty.obstacles == ()
