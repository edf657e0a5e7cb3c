"""The tracker's choice of the estimator's model for a field (the model of two fields ago)."""

from __future__ import annotations

from swingstrike.vision.estimator_models import DEFAULT_FIELD_PERIOD_NS, EstimatorModels

P = 40_000_000       # 25 fields/s


def test_each_field_gets_the_newest_model_two_fields_older_than_itself() -> None:
    m: EstimatorModels[str] = EstimatorModels()
    assert not m and m.for_field(10 * P) == {}
    for k in range(1, 9):                       # a model after every field, of both balls
        m.add(k * P, 0, f"b0@{k}")
        m.add(k * P, 1, f"b1@{k}")
    assert m
    # exposure 10 P: models up to 10 P - 1.5 P = 8.5 P qualify: those of field 8
    assert m.for_field(10 * P) == {0: "b0@8", 1: "b1@8"}
    assert m.for_field(11 * P) == {0: "b0@8", 1: "b1@8"}     # none newer has come
    # models that arrive late (a race) do not change the choice for an older field
    m.add(9 * P, 0, "b0@9")
    m.add(10 * P, 0, "b0@10")
    assert m.for_field(12 * P)[0] == "b0@10"                  # 12 P - 1.5 P = 10.5 P
    assert m.for_field(12 * P)[1] == "b1@8"


def test_the_field_period_is_taken_from_the_exposures() -> None:
    m: EstimatorModels[str] = EstimatorModels()
    assert m.period_ns == DEFAULT_FIELD_PERIOD_NS
    fast = 1_000_000                            # 1000 fields/s
    m.add(100 * fast, 0, "old")
    m.add(103 * fast, 0, "new")
    m.for_field(104 * fast)                     # the first field: the default period
    assert m.for_field(105 * fast) == {0: "new"} and m.period_ns == fast


def test_a_new_trial_forgets_every_model() -> None:
    m: EstimatorModels[str] = EstimatorModels()
    m.add(P, 0, "x")
    m.clear()
    assert not m and m.for_field(10 * P) == {}


def test_only_the_recent_models_are_kept() -> None:
    m: EstimatorModels[int] = EstimatorModels()
    for k in range(100):
        m.add(k * P, 0, k)
    # a field so late that every kept model qualifies gets the newest; one so early that
    # only the long-dropped ones would, gets none
    assert m.for_field(1000 * P) == {0: 99}
    assert m.for_field(3 * P) == {}
