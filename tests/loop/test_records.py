"""One JSON-lines format: typed records, a torn last line repaired the one way."""
import pytest

from ubotorch.loop.records import DoneRecord, EvaluationRecord, JsonLines, RobustnessRecord, parse_record


def _evaluation(index):
    return EvaluationRecord(index=index, phase="init", x=[0.5], x_unit=[0.5], y=1.0, failed=False, error=None,
                            incumbent=[0.5], incumbent_uo=None, best_observed=1.0, fit_seconds=0.0,
                            acq_seconds=0.0, lengthscales=None, raw_lengthscales=None)


def test_records_round_trip_and_read_like_dicts(tmp_path):
    log = JsonLines(tmp_path / "log.jsonl")
    log.append({"type": "config", "version": 1})
    log.append(_evaluation(0))
    log.append(RobustnessRecord(0, 5, [0.5], 10, 1.0, 0.5, 0.1, seconds=2.0))
    config, evaluation, robustness = log.read()
    assert config == {"type": "config", "version": 1}
    assert evaluation == _evaluation(0) and evaluation["y"] == 1.0 and evaluation.y == 1.0
    assert "phase" in evaluation and "nothing" not in evaluation and evaluation.get("nothing", 3) == 3
    assert isinstance(robustness, RobustnessRecord) and robustness["type"] == "robustness"
    assert list(evaluation.keys())[0] == "type"
    assert parse_record(DoneRecord(1, 0, 1, 1.0, [0.5], None).to_dict()).x_best == [0.5]


def test_a_torn_last_line_is_ignored_and_cut_only_on_repair(tmp_path):
    path = tmp_path / "log.jsonl"
    log = JsonLines(path)
    log.append(_evaluation(0))
    log.append(_evaluation(1))
    data = path.read_bytes()
    path.write_bytes(data[:-25])  # a kill in the middle of the second line
    assert [r.index for r in log.read()] == [0]
    assert path.read_bytes() == data[:-25], "reading alone changes nothing"
    assert [r.index for r in log.read(repair=True)] == [0]
    assert path.read_bytes().endswith(b"\n") and path.read_bytes().count(b"\n") == 1
    log.append(_evaluation(1))
    assert [r.index for r in log.read()] == [0, 1]


def test_missing_file_has_no_records(tmp_path):
    assert JsonLines(tmp_path / "none.jsonl").read() == [] and not JsonLines(tmp_path / "none.jsonl").exists()


def test_compacted_file_reads_and_appends_as_the_plain_one(tmp_path):
    import lzma

    from ubotorch.loop.records import JsonLines

    log = JsonLines(tmp_path / "run.jsonl")
    assert not log.compact()  # nothing to compact yet
    log.append({"type": "x", "i": 0})
    log.append({"type": "x", "i": 1})
    with open(log.path, "a") as handle:
        handle.write('{"type": "x", "i"')  # a torn last line is not compacted
    assert log.compact() and not log.path.exists()
    assert lzma.decompress(log.compressed_path.read_bytes()).count(b"\n") == 2
    assert [r["i"] for r in log.read_raw()] == [0, 1] and log.exists()
    log.append({"type": "x", "i": 2})  # inflates, then appends
    assert not log.compressed_path.exists() and [r["i"] for r in log.read_raw()] == [0, 1, 2]
    # A kill between renaming the twin into place and removing the other: the plain file wins.
    log.compact()
    log.path.write_text('{"type": "x", "i": 0}\n{"type": "x", "i": 1}\n{"type": "x", "i": 2}\n{"type": "x", "i": 3}\n')
    assert [r["i"] for r in log.read_raw()] == [0, 1, 2, 3]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.jsonl", "run.jsonl.xz"]


def test_lengthscales_are_not_written_beside_the_raw_state_and_read_back_as_its_exp(tmp_path):
    import math

    raw = [[-1.5, 0.25], [0.0, 2.0]]
    fitted = _evaluation(0)
    fitted.raw_lengthscales = raw
    fitted.lengthscales = [[math.exp(v) for v in row] for row in raw]
    log = JsonLines(tmp_path / "log.jsonl")
    log.append(fitted)
    log.append(_evaluation(1))  # before any fit: neither is known, both stay None
    assert "lengthscales" not in log.read_raw()[0] and log.read_raw()[1]["lengthscales"] is None
    first, second = log.read()
    assert first.raw_lengthscales == raw and second.lengthscales is None
    for row, expected in zip(first.lengthscales, fitted.lengthscales):
        assert row == [pytest.approx(v, rel=1e-15) for v in expected]


def test_compress_rewrites_old_evaluation_lines_lean_and_leaves_the_others(tmp_path):
    import json
    import lzma

    from ubotorch.experiments.framework.compress import compress_folder

    runs = tmp_path / "runs"
    runs.mkdir()
    old = {**_evaluation(0).to_dict(), "lengthscales": [[1.0]], "raw_lengthscales": [[0.0]]}
    other = {"type": "config", "lengthscales": [[3.0]], "raw_lengthscales": [[0.0]]}
    text = json.dumps(other) + "\n" + json.dumps(old) + "\n"
    (runs / "a.loop.jsonl").write_text(text)
    (runs / "b.loop.jsonl.xz").write_bytes(lzma.compress(text.encode()))
    assert compress_folder(str(tmp_path))[0] == 2
    for name in ("a", "b"):
        lines = lzma.decompress((runs / f"{name}.loop.jsonl.xz").read_bytes()).decode().splitlines()
        assert lines[0] == json.dumps(other) and json.loads(lines[1]) == {
            k: v for k, v in old.items() if k != "lengthscales"}
        assert JsonLines(runs / f"{name}.loop.jsonl").read()[1].lengthscales == [[1.0]]
    assert compress_folder(str(tmp_path))[0] == 0  # lean and compacted: nothing left to do


def test_compress_keeps_trial_files_byte_for_byte(tmp_path):
    import lzma

    from ubotorch.experiments.framework.compress import compress_folder

    (tmp_path / "runs").mkdir()
    trials = tmp_path / "validation"
    trials.mkdir()
    text = '{"type": "validation", "lengthscales": [[1.0]]}\n{"type": "trial", "index": 0}\n{"type": "tri'
    (trials / "glass-bo-000.jsonl").write_text(text)
    assert compress_folder(str(tmp_path))[0] == 1
    assert not (trials / "glass-bo-000.jsonl").exists()
    assert lzma.decompress((trials / "glass-bo-000.jsonl.xz").read_bytes()).decode() == text[: text.rfind("\n") + 1]
    assert [r["type"] for r in JsonLines(trials / "glass-bo-000.jsonl").read_raw()] == ["validation", "trial"]


def test_resuming_a_compacted_log_writes_no_second_config_line(tmp_path):
    import torch

    from ubotorch import BayesianOptimizer
    from ubotorch.loop.records import JsonLines

    log = tmp_path / "log.jsonl"
    box = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    first = BayesianOptimizer(box, acquisition="ei", hyperparameters="map", n_init=3, log_path=log)
    first.run(lambda x: float(-(x ** 2).sum()), 4, progress=False)
    assert JsonLines(log).compact() and not log.exists()
    resumed = BayesianOptimizer.resume(log)
    resumed.run(lambda x: float(-(x ** 2).sum()), 5, progress=False)
    rows = JsonLines(log).read_raw()
    assert [r["type"] for r in rows].count("config") == 1
    assert len([r for r in rows if r["type"] == "evaluation"]) == len(resumed.history) > len(first.history)
