"""`sslrl analysis dataset | metrics | correlate` on a tiny dataset and checkpoint."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sslrl.cli import main
from sslrl.recording.reader import load_bag
from sslrl_core.analysis import pearson

TINY = ["--env", "dmc:cartpole-swingup", "--env-arg", "time_limit=1", "--seed", "1", "--seed-steps", "3",
        "--batch-size", "8", "--image-size", "40", "--set", "rl_aug.out_size=32", "--set", "rl_aug.magnitude=40",
        "--set", "ssl_aug.out_size=32", "--set", "ssl_aug.magnitude=40", "--set", "hidden_dim=32",
        "--eval-episodes", "1", "--fast-render", "--threads", "1", "--quiet"]


@pytest.mark.slow
def test_dataset_metrics_and_correlation(tmp_path, capsys):
    data = tmp_path / "data"
    assert main(["analysis", "dataset", "--out", str(data), "--runs", "2", "--steps", "160", "--image-size", "40",
                 "--time-limit", "1", "--seed-steps", "5", "--batch-size", "8", "--hidden-dim", "16",
                 "--fast-render", "--quiet"]) == 0
    for run in (data / "run_0", data / "run_1"):
        loaded = load_bag(run)
        assert len(loaded.buffer) == 20 and loaded.meta.info["policy"] == "state-sac"
        states = loaded.values("state")
        assert states.shape == (20, 5) and np.isfinite(states).all()  # cartpole: cart, cos, sin, 2 velocities
        assert [e.length for e in loaded.episodes] == [13, 7]
    capsys.readouterr()

    run = tmp_path / "agent"
    assert main(["train", *TINY, "--steps", "64", "--out", str(run)]) == 0
    results = tmp_path / "metrics.jsonl"
    capsys.readouterr()
    assert main(["analysis", "metrics", "--checkpoint", str(run), "--dataset", str(data), "--out", str(results),
                 "--epochs", "2", "--quiet"]) == 0
    (record,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert record["samples"] == 40 and record["step"] == 64
    for key in ("score", "dynamic_awareness", "orthogonality", "diversity", "prediction_mse"):
        assert math.isfinite(record[key]), key
    assert 0 <= record["orthogonality"] <= 1 and 0 <= record["diversity"] <= 1

    records = [record, {**record, "score": record["score"] + 10, "prediction_mse": record["prediction_mse"] / 2},
               {**record, "score": record["score"] + 30, "prediction_mse": record["prediction_mse"] / 3}]
    results.write_text("".join(json.dumps(r) + "\n" for r in records))
    capsys.readouterr()
    assert main(["analysis", "correlate", str(results)]) == 0
    table = json.loads(capsys.readouterr().out.splitlines()[-1])["pearson"]
    assert table["prediction_mse"] == pytest.approx(pearson([r["score"] for r in records],
                                                            [r["prediction_mse"] for r in records]))
