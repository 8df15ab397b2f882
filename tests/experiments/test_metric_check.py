"""``ubotorch validate metrics``: each static metric against the held rate."""
import itertools
import json

import numpy as np
import pytest
from scipy import stats

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.validation.metric_check import METRIC_NAMES, auroc, metric_summary
from ubotorch.loop.records import JsonLines


def _brute_force_auroc(scores, positive):
    pairs = [(p, n) for p, n in itertools.product(
        [s for s, y in zip(scores, positive) if y], [s for s, y in zip(scores, positive) if not y])]
    return sum(1.0 if p > n else 0.5 if p == n else 0.0 for p, n in pairs) / len(pairs)


def test_auroc_counts_ordered_pairs_and_half_the_ties():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 5, 40).astype(float)  # many ties
    positive = rng.random(40) < 0.4
    assert auroc(scores, positive) == pytest.approx(_brute_force_auroc(scores, positive), abs=1e-12)
    assert auroc([1, 2, 3, 4], [False, False, True, True]) == 1.0
    assert auroc([1, 2, 3, 4], [True, True, False, False]) == 0.0
    assert auroc([1, 2], [True, True]) is None and auroc([1, 2], [False, False]) is None


def test_summary_gives_spearman_and_auroc_per_metric(tmp_path):
    rng = np.random.default_rng(1)
    log = JsonLines(tmp_path / "glass.jsonl")
    log.append({"type": "header", "trials": 20, "noise": 0.03})
    rows = []
    for index in range(30):
        held = int(rng.integers(0, 21))
        metrics = {"hold_margin": held + rng.normal(), "ferrari_canny": rng.random(), "simox_volume": rng.random(),
                   "force_closure": float(held > 5)}
        rows.append((metrics, held))
        log.append({"type": "grasp", "index": index, "metrics": metrics, "held": held, "trials": 20})
    entry = metric_summary(tmp_path, ["glass", "mug"])["objects"]
    assert list(entry) == ["glass"], "an object without a file is left out"
    glass = entry["glass"]
    rate = np.array([h / 20 for _, h in rows])
    assert glass["grasps"] == 30 and glass["holding"] == int((rate >= 0.5).sum())
    for metric in METRIC_NAMES:
        scores = [m[metric] for m, _ in rows]
        assert glass["spearman"][metric] == pytest.approx(stats.spearmanr(scores, rate).statistic)
        assert glass["auroc"][metric] == pytest.approx(_brute_force_auroc(scores, rate >= 0.5))
    # The margin was built to follow the held count: it predicts, the random metrics do not.
    assert glass["spearman"]["hold_margin"] > 0.9 and abs(glass["spearman"]["ferrari_canny"]) < 0.5


def test_the_command_writes_resumes_and_refuses_other_settings(tmp_path, capsys):
    out = tmp_path / "check"
    (out / "metrics").mkdir(parents=True)
    earlier = JsonLines(out / "metrics" / "mug.jsonl")  # another object's check, run before
    earlier.append({"type": "header", "trials": 2, "noise": 0.03})
    for index, held in enumerate((0, 1, 2)):
        earlier.append({"type": "grasp", "index": index, "held": held, "trials": 2,
                        "metrics": {name: float(held) for name in METRIC_NAMES}})
    args = ["validate", "metrics", "--grasps", "2", "--trials", "2", "--objects", "bunny", "--quiet", "--out", str(out)]
    assert cli_main(args) == 0
    assert json.loads((out / "metrics.json").read_text())["objects"]["mug"]["grasps"] == 3, "the mug's is kept"
    lines = JsonLines(out / "metrics" / "bunny.jsonl").read_raw()
    assert [line["type"] for line in lines] == ["header", "grasp", "grasp"]
    assert all(line["trials"] == 2 and set(line["metrics"]) == set(METRIC_NAMES) for line in lines[1:])
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["objects"]["bunny"]["grasps"] == 2 and (out / "metrics_bunny.png").stat().st_size > 1000
    # One more grasp: the first two are kept, not rerun.
    assert cli_main([*args[:3], "3", *args[4:]]) == 0
    again = JsonLines(out / "metrics" / "bunny.jsonl").read_raw()
    assert again[:3] == lines and len(again) == 4
    before = (out / "metrics" / "bunny.jsonl").read_bytes()
    with pytest.raises(SystemExit) as exit_info:
        cli_main([*args[:5], "5", *args[6:]])
    assert exit_info.value.code == 2 and "other settings" in capsys.readouterr().err
    assert (out / "metrics" / "bunny.jsonl").read_bytes() == before


@pytest.mark.parametrize("bad, message", [(["--grasps", "0"], "--grasps must be >= 1"),
                                          (["--objects", "teapot"], "--objects must be among"),
                                          (["--noise", "-1"], "--noise must be >= 0")])
def test_bad_options_are_one_line_errors_before_anything_is_written(tmp_path, capsys, bad, message):
    out = tmp_path / "refused"
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["validate", "metrics", *bad, "--out", str(out)])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err and not out.exists()
