"""benchmarks/bench_learning.py: each learner's seeds train in folders of their own, and a bad
override is one line and exit status 2."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_learning.py"
spec = importlib.util.spec_from_file_location("bench_learning", SCRIPT)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)


def test_two_learners_at_the_default_tag_train_in_different_folders() -> None:
    # Before, both were out/learning/default-seed0: A2C's seed 0 after DDPG's met DDPG's checkpoint.
    assert bench.run_folder("out/l.json", None, "ddpg", 0) == Path("out/learning/ddpg-seed0")
    assert bench.run_folder("out/l.json", None, "a2c", 0) == Path("out/learning/a2c-seed0")
    assert bench.run_folder("out/l.json", "mine", "a2c", 3) == Path("out/learning/mine-seed3")


def test_a_bad_override_prints_one_line_and_exits_with_status_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "learning.json"
    argv = [str(SCRIPT), "--seeds", "0", "--out", str(out), "algo.gamma=2"]
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as stop:
        bench.main()
    assert stop.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "algo.gamma" in lines[0] and "2" in lines[0]
    assert not out.exists() and not (tmp_path / "learning").exists()
