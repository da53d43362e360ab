"""Schedules of sb3_ddpg_ext.schedules: values, string forms, parsing, errors (issue 3)."""

import math

import numpy as np
import pytest

from sb3_ddpg_ext.schedules import (
    ConstantSchedule,
    CosineSchedule,
    ExponentialSchedule,
    LinearSchedule,
    PiecewiseLinearSchedule,
    Schedule,
    parse_schedule,
)

# schedule, its string form, its values at progress_remaining 1, 0.5 and 0
CASES = [
    (ConstantSchedule(0.3), "const_0.3", (0.3, 0.3, 0.3)),
    (ConstantSchedule(0.3, floor=0.1), "const_0.3_0.1", (0.3, 0.3, 0.3)),
    (LinearSchedule(0.3), "lin_0.3", (0.3, 0.15, 0.0)),
    (LinearSchedule(1.0, floor=0.1), "lin_1_0.1", (1.0, 0.55, 0.1)),
    (LinearSchedule(0.3, 0.1, end_fraction=0.5), "lin_0.3_0.1_0.5", (0.3, 0.1, 0.1)),
    (LinearSchedule(0.3, 0.0, end_fraction=0.25), "lin_0.3_0_0.25", (0.3, 0.0, 0.0)),
    (ExponentialSchedule(0.3, 0.003), "exp_0.3_0.003", (0.3, 0.03, 0.003)),
    (ExponentialSchedule(1.0, 0.01, end_fraction=0.5), "exp_1_0.01_0.5", (1.0, 0.01, 0.01)),
    (CosineSchedule(0.3), "cos_0.3", (0.3, 0.15, 0.0)),
    (CosineSchedule(0.4, floor=0.1), "cos_0.4_0.1", (0.4, 0.25, 0.1)),
    (CosineSchedule(0.4, 0.1, end_fraction=0.5), "cos_0.4_0.1_0.5", (0.4, 0.1, 0.1)),
    (PiecewiseLinearSchedule([(1, 0.3), (0.5, 0.1), (0, 0.05)]), "pw_1:0.3_0.5:0.1_0:0.05", (0.3, 0.1, 0.05)),
    (PiecewiseLinearSchedule([(0, 0.0), (1, 0.3)], floor=0.08), "pw_1:0.3_0:0_0.08", (0.3, 0.15, 0.08)),
    (PiecewiseLinearSchedule([(0.8, 0.5), (0.2, 0.1)]), "pw_0.8:0.5_0.2:0.1", (0.5, 0.3, 0.1)),
    (LinearSchedule(1e-3), "lin_0.001", (1e-3, 5e-4, 0.0)),
    (LinearSchedule(2.5e-5), "lin_2.5e-05", (2.5e-5, 1.25e-5, 0.0)),
]


@pytest.mark.parametrize("schedule, text, values", CASES, ids=[text for _, text, _ in CASES])
def test_values_string_and_round_trip(schedule: Schedule, text: str, values: tuple[float, float, float]):
    assert [schedule(p) for p in (1.0, 0.5, 0.0)] == pytest.approx(values, rel=1e-12, abs=1e-15)
    assert str(schedule) == text
    parsed = parse_schedule(text)
    assert type(parsed) is type(schedule)
    assert parsed == schedule
    assert str(parsed) == text
    for p in (1.0, 0.9, 0.5, 0.37, 0.0):
        assert parsed(p) == schedule(p)
    assert eval(repr(schedule), {"parse_schedule": parse_schedule}) == schedule


def test_zoo_linear_is_progress_times_value():
    schedule = parse_schedule("lin_0.3")
    for p in (1.0, 0.8, 0.33, 0.0):
        assert schedule(p) == pytest.approx(0.3 * p)


def test_shapes_between_the_points():
    # exponential: constant ratio over equal stretches; cosine: flat at both ends
    exp = ExponentialSchedule(1.0, 0.01)
    assert exp(0.75) / exp(1.0) == pytest.approx(exp(0.25) / exp(0.5))
    cos = CosineSchedule(1.0)
    assert 1.0 - cos(0.99) < 0.05 * (1.0 - LinearSchedule(1.0)(0.99))
    assert cos(0.25) == pytest.approx(0.5 * (1 + math.cos(math.pi * 0.75)))
    assert LinearSchedule(0.3, 0.1, end_fraction=0.5)(0.75) == pytest.approx(0.2)


def test_progress_outside_unit_interval_is_clipped():
    schedule = LinearSchedule(1.0, 0.1)
    assert schedule(-0.05) == pytest.approx(0.1)  # SB3's progress steps below 0 with several envs
    assert schedule(1.2) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "value, expected",
    [(0.3, ConstantSchedule(0.3)), (1, ConstantSchedule(1.0)), ("0.3", ConstantSchedule(0.3)), (" lin_1 ", None)],
)
def test_parse_numbers_and_numeric_strings(value, expected):
    parsed = parse_schedule(value)
    if expected is not None:
        assert parsed == expected
    else:
        assert parsed == LinearSchedule(1.0)


def test_parse_passes_objects_and_callables_through():
    schedule = CosineSchedule(0.2)
    assert parse_schedule(schedule) is schedule

    def fn(p: float) -> float:
        return 0.1 * p

    assert parse_schedule(fn) is fn


@pytest.mark.parametrize(
    "text, match",
    [
        ("linear_0.3", "unknown schedule 'linear_0.3'"),
        ("lin", "unknown schedule 'lin'"),
        ("banana", "unknown schedule 'banana'"),
        ("lin_abc", "bad schedule 'lin_abc'"),
        ("lin_0.3_0.1_0.5_9", "bad schedule 'lin_0.3_0.1_0.5_9'"),
        ("lin_0.1_0.3", r"bad schedule 'lin_0.1_0.3'.*floor=0.3 is above the start value 0.1"),
        ("cos_0.1_0.2", "floor=0.2 is above"),
        ("exp_0.3", r"bad schedule 'exp_0.3'"),
        ("exp_0.3_0", "positive floor"),
        ("lin_0.3_0_0", "end_fraction must be in"),
        ("lin_-0.3", "start must be non-negative"),
        ("-1", r"bad schedule '-1'.*non-negative"),
        ("pw_1:0.3_x", "bad schedule 'pw_1:0.3_x'"),
        ("pw_1:0.3_0.5:0.1_0.5:0.2", "must not repeat"),
        ("pw_1.5:0.3", r"must be in \[0, 1\]"),
        ("pw_1:0.1_0.2", "floor=0.2 is above"),
        ("pw_", "at least one"),
    ],
)
def test_bad_strings_name_the_value(text: str, match: str):
    with pytest.raises(ValueError, match=match):
        parse_schedule(text)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: ConstantSchedule(0.1, floor=0.2), "floor=0.2 is above"),
        (lambda: LinearSchedule(0.1, floor=0.5), "floor=0.5 is above the start value 0.1"),
        (lambda: ExponentialSchedule(0.1, 0.2), "floor=0.2 is above"),
        (lambda: CosineSchedule(-0.1), "start must be non-negative, got -0.1"),
        (lambda: LinearSchedule(float("nan")), "start must be a finite number"),
        (lambda: PiecewiseLinearSchedule([(1, 0.3), (-0.5, 0.1)]), r"point \(-0.5, 0.1\) must be in \[0, 1\]"),
        (lambda: LinearSchedule(1.0, end_fraction=1.5), "end_fraction must be in"),
        (lambda: PiecewiseLinearSchedule([]), "at least one"),
        (lambda: PiecewiseLinearSchedule([(1, -0.1)]), "non-negative"),
    ],
)
def test_bad_arguments_name_the_value(build, match: str):
    with pytest.raises(ValueError, match=match):
        build()


@pytest.mark.parametrize("value", [None, True, [0.3], {"lin": 0.3}])
def test_parse_rejects_other_types(value):
    with pytest.raises(TypeError, match="schedule must be"):
        parse_schedule(value)


def test_type_errors_for_non_numbers():
    with pytest.raises(TypeError, match="start must be a number"):
        LinearSchedule("0.3")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="points must be"):
        PiecewiseLinearSchedule([0.3])  # type: ignore[list-item]


def test_schedules_are_hashable_and_compare_by_value():
    assert {LinearSchedule(0.3), parse_schedule("lin_0.3")} == {LinearSchedule(0.3)}
    assert LinearSchedule(0.3) != CosineSchedule(0.3)
    assert LinearSchedule(0.3) != "lin_0.3"


def test_numpy_scalars_are_accepted():
    assert LinearSchedule(np.float32(1.0), np.float64(0.25), np.float32(0.5)) == LinearSchedule(1.0, 0.25, 0.5)
    assert type(LinearSchedule(np.float32(0.5)).start) is float
    assert parse_schedule(np.float64(0.3)) == ConstantSchedule(0.3)
    assert parse_schedule(np.int64(1)) == ConstantSchedule(1.0)
    assert ExponentialSchedule(np.int32(1), np.float16(0.5)) == ExponentialSchedule(1.0, 0.5)
    points = PiecewiseLinearSchedule([(np.float64(1), np.float32(0.5)), (np.int64(0), np.float64(0.1))])
    assert points == PiecewiseLinearSchedule([(1, 0.5), (0, 0.1)])


@pytest.mark.parametrize(
    "build",
    [
        lambda: ConstantSchedule(True),
        lambda: LinearSchedule(1.0, floor=False),
        lambda: CosineSchedule(1.0, end_fraction=True),
        lambda: PiecewiseLinearSchedule([(True, 0.3)]),
        lambda: PiecewiseLinearSchedule([(1, np.True_)]),
    ],
)
def test_booleans_are_refused(build):
    with pytest.raises(TypeError, match="must be a number"):
        build()
