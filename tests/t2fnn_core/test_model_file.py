"""Model files: round trip, versioning, and clear errors for bad files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from t2fnn_core import IT2FNN, T1FNN, ModelFileError, load_model, paper_model
from t2fnn_core.model_file import save_model


def test_round_trip_is_exact(tmp_path: Path) -> None:
    model = paper_model()
    theta = np.random.default_rng(0).uniform(-6, 6, (100, 2))
    path = tmp_path / "m.json"
    model.save(path)
    loaded = IT2FNN.load(path)
    np.testing.assert_array_equal(loaded.weights_lower, model.weights_lower)
    np.testing.assert_array_equal(loaded.predict(theta), model.predict(theta))
    assert loaded.metadata == model.metadata
    t1_path = tmp_path / "t1.json"
    model.to_t1().save(t1_path)
    t1 = load_model(t1_path)
    assert isinstance(t1, T1FNN)
    np.testing.assert_array_equal(t1.predict(theta), model.to_t1().predict(theta))
    with pytest.raises(ModelFileError, match="kind"):
        IT2FNN.load(t1_path)


def write(tmp_path: Path, mutate) -> Path:
    path = tmp_path / "bad.json"
    paper_model().save(path)
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(kind="t3"), "kind"),
        (lambda d: d.update(tnorm="max"), "tnorm"),
        (lambda d: d.pop("inputs"), "inputs"),
        (
            lambda d: d["inputs"][1]["sigma_lower_deg"].__setitem__(2, -1.0),
            "inputs[1].sigma_lower_deg",
        ),
        (
            lambda d: d["inputs"][0]["sigma_upper_deg"].__setitem__(0, 0.5),
            "inputs[0].sigma_upper_deg",
        ),
        (lambda d: d["inputs"][0]["centres_deg"].append(9.0), "inputs[0].sigma_lower_deg"),
        (lambda d: d["inputs"][0].update(universe_deg=[6, -6]), "inputs[0].universe_deg"),
        (lambda d: d["weights_lower_mm"].pop(), "weights_lower_mm"),
        (lambda d: d["weights_upper_mm"][3].__setitem__(1, "x"), "weights_upper_mm[3]"),
        (lambda d: d["weights_lower_mm"][0].__setitem__(0, 1e9), "weights_lower_mm"),
        (lambda d: d.update(outputs=[]), "outputs"),
    ],
)
def test_bad_fields_are_named(tmp_path: Path, mutate, field: str) -> None:
    path = write(tmp_path, mutate)
    with pytest.raises(ModelFileError) as error:
        load_model(path)
    message = str(error.value)
    assert str(path) in message and f"'{field}'" in message


def test_non_finite_weight_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    paper_model().save(path)
    path.write_text(path.read_text().replace("34.6384", "NaN", 1))
    with pytest.raises(ModelFileError, match="finite"):
        load_model(path)


def test_missing_and_corrupt_files(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="no such model file"):
        load_model(tmp_path / "absent.json")
    broken = tmp_path / "broken.json"
    paper_model().save(broken)
    broken.write_text(broken.read_text()[:200])
    with pytest.raises(ModelFileError, match="not JSON"):
        load_model(broken)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ModelFileError):
        load_model(binary)


def test_only_a_network_is_saved(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="not a model: RuleGrid"):
        save_model(paper_model().rules, tmp_path / "rules.json")
    assert not list(tmp_path.iterdir())
