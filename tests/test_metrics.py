import numpy as np
import pytest

from drivable.metrics import confusion_matrix, format_table, scores_from_confusion, scores_to_json


def test_scores_of_a_known_confusion_matrix():
    gt = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    pred = np.array([0, 0, 1, 1, 1, 2, 1, 0])
    conf = confusion_matrix(pred, gt)
    assert conf.tolist() == [[2, 1, 0], [0, 2, 0], [1, 1, 1]]
    s = scores_from_confusion(conf)
    assert s.classes["unknown"].precision == pytest.approx(2 / 3)
    assert s.classes["unknown"].recall == pytest.approx(2 / 3)
    assert s.classes["unknown"].iou == pytest.approx(2 / 4)
    assert s.classes["drivable"].precision == pytest.approx(2 / 4)
    assert s.classes["drivable"].iou == pytest.approx(2 / 4)
    assert s.classes["anomaly"].recall == pytest.approx(1 / 3)
    assert s.classes["anomaly"].f1 == pytest.approx(2 * 1 * (1 / 3) / (1 + 1 / 3))
    assert s.mean.iou == pytest.approx(np.mean([0.5, 0.5, 1 / 3]))


def test_pooling_is_not_averaging():
    a = confusion_matrix(np.array([1, 1]), np.array([1, 1]))
    b = confusion_matrix(np.array([0, 0, 0, 0, 0, 0]), np.array([1, 1, 1, 1, 1, 0]))
    pooled = scores_from_confusion(a + b)
    assert pooled.classes["drivable"].iou == pytest.approx(2 / 7)


def test_json_shape_and_table():
    conf = confusion_matrix(np.array([0, 1, 2]), np.array([0, 1, 2]))
    s = scores_from_confusion(conf)
    js = scores_to_json(s, {"f": s})
    assert set(js) == {"classes", "mean", "mean_over", "frames"}
    assert set(js["classes"]) == {"unknown", "drivable", "anomaly"}
    assert set(js["classes"]["anomaly"]) == {"precision", "recall", "iou", "f1"}
    assert js["frames"]["f"]["miou"] == 1.0
    assert "All" in format_table({"x": s})


def test_bad_predictions_are_rejected():
    with pytest.raises(ValueError):
        confusion_matrix(np.array([0, 3]), np.array([0, 1]))
    with pytest.raises(ValueError):
        confusion_matrix(np.zeros((2, 2)), np.zeros((3, 3)))
