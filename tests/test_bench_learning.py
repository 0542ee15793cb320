"""benchmarks/bench_learning.py: each learner's seeds train in folders of their own, and a bad
override is one line and exit status 2."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_learning.py"
spec = importlib.util.spec_from_file_location("bench_learning", SCRIPT)
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)


class _Trained:
    """What ``train`` returns, as far as the benchmark reads it: a run that never solved."""

    counters = {"frames": 2048}
    eval = {
        "paper": {
            "success_rate": 0.0,
            "reach_rate": 0.0,
            "collisions": 0.0,
            "path_length_m": None,
            "path_ratio": None,
            "turns": None,
        }
    }


@pytest.mark.parametrize(("tag", "folder"), [(None, "a2c-seed0"), ("mine", "mine-seed0")])
def test_a_learner_trains_in_a_folder_named_after_it_unless_a_tag_is_given(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    tag: str | None,
    folder: str,
) -> None:
    # Before, every learner's seed 0 was learning/default-seed0, so an A2C run beside a DDPG run of
    # the same seed and --out folder met DDPG's checkpoint there.
    folders = []
    monkeypatch.setattr(
        bench, "train", lambda cfg, run_dir, overrides: folders.append(run_dir) or _Trained()
    )
    out = tmp_path / "learning.json"
    argv = [
        str(SCRIPT),
        "--seeds",
        "0",
        "--out",
        str(out),
        *(["--tag", tag] if tag else []),
        "algo=a2c",
    ]
    monkeypatch.setattr(sys, "argv", argv)
    bench.main()
    assert folders == [tmp_path / "learning" / folder]
    record = json.loads(out.read_text())
    assert record["tag"] == (tag or "a2c")
    assert [row["seed"] for row in record["rows"]] == [0]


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
    assert lines[0] == "error: algo.gamma: 2.0 must be in (0, 1]"
