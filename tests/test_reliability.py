"""Nothing lost, nothing silent: runs are what they say they are, the env never breaks silently,
every setting is checked before work starts, and the package installs as a package.

Each test here is one promise of the README's "Reliability" section.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import typing
from pathlib import Path

import pytest
import torch
import yaml
from conftest import REPO, run_in_process, sandbox_env
from mlflow import MlflowClient

import usv_rl.gym_adapter  # noqa: F401  (registers usv_rl/USV-v0)
from usv_rl import compose, make_env, training
from usv_rl.checkpoint import TRAINING_KEYS
from usv_rl.config import ALGO_SCHEMAS, SCHEMAS
from usv_rl.errors import UsvConfigError
from usv_rl.fields import Range
from usv_rl.jsonfile import write_json
from usv_rl.maps import MAX_OBSTACLES, MAX_SIDE_CELLS, load_map

# Its tests share slow fixtures: one pytest-xdist worker runs them all.
pytestmark = pytest.mark.xdist_group("reliability")

QUICK = ["budget=smoke", "budget.eval_episodes=1", "budget.eval_maps=1", "env.max_steps=50"]
STALE_TAG = "usv_rl.stale_run"


def one_error_line(capsys) -> str:
    """The single line an app printed on stderr."""
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


def client_for(store: Path) -> MlflowClient:
    return MlflowClient(tracking_uri=f"sqlite:///{store / 'mlflow.db'}")


def only_run(store: Path):
    client = client_for(store)
    (run,) = client.search_runs([client.get_experiment_by_name("usv-rl").experiment_id])
    return client, run


@pytest.fixture(scope="module")
def harbor_a2c(tmp_path_factory) -> tuple[Path, Path]:
    """An A2C run on the harbor map under the paper's reward, 512 frames (store, run folder)."""
    root = tmp_path_factory.mktemp("harbor")
    args = ["map=harbor", "reward=paper", "algo=a2c_smoke", *QUICK, "budget.total_frames=512"]
    args += [f"logger.store_dir={root / 'store'}", f"hydra.run.dir={root / 'run'}"]
    with pytest.MonkeyPatch.context() as mp:
        assert run_in_process(mp, root, "train", *args) == 0
    return root / "store", root / "run"


# ------------------------------------------------------------------ 1. resume is that run
def test_resume_trains_the_checkpoints_own_problem(harbor_a2c, tmp_path, monkeypatch):
    store, run_dir = harbor_a2c
    args = [f"resume={run_dir / 'checkpoint.pt'}", "budget.total_frames=1024"]
    args += [f"logger.store_dir={store}", f"hydra.run.dir={tmp_path / 'resumed'}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    state = torch.load(tmp_path / "resumed" / "checkpoint.pt", weights_only=False)
    config = state["config"]
    assert (config["map"]["name"], config["reward"]["name"], config["algo"]["name"]) == (
        "harbor",
        "paper",
        "a2c",
    )
    assert config["budget"]["total_frames"] == 1024 and state["counters"]["frames"] == 1024
    client, run = only_run(store)  # the same MLflow run, tags still the checkpoint's
    assert (run.data.tags["map"], run.data.tags["reward"]) == ("harbor", "paper")
    assert run.data.tags["usv_rl.resumed_with"] == "budget.total_frames=1024 " + args[2]


@pytest.mark.parametrize(
    "override", ["map=paper", "reward=shaped", "algo=ddpg", "env.n_rays=8", "seed=3"]
)
def test_resume_refuses_overrides_that_change_the_problem(
    harbor_a2c, tmp_path, monkeypatch, capsys, override
):
    store, run_dir = harbor_a2c
    args = [f"resume={run_dir}", override, f"logger.store_dir={store}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 2
    key = override.split("=")[0]
    assert one_error_line(capsys).startswith(f"error: {key}: '{override}' would change the run")


# ------------------------------------------------------------------ 2. a folder per run
def test_runs_started_in_one_second_get_folders_of_their_own(monkeypatch, tmp_path, capsys):
    folders = []
    for _ in range(3):
        assert run_in_process(monkeypatch, tmp_path, "train", "--cfg", "hydra", "--resolve") == 0
        hydra = yaml.safe_load(capsys.readouterr().out)["hydra"]
        folders += [hydra["run"]["dir"], hydra["sweep"]["dir"]]
    assert len(set(folders)) == len(folders)
    assert all(f.startswith(("outputs/runs/20", "outputs/multirun/20")) for f in folders)


def test_a_new_run_refuses_a_folder_with_another_runs_checkpoint(
    harbor_a2c, tmp_path, monkeypatch, capsys
):
    store, run_dir = harbor_a2c
    before = (run_dir / "checkpoint.pt").read_bytes()
    args = ["algo=a2c_smoke", *QUICK, f"hydra.run.dir={run_dir}", f"logger.store_dir={store}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 2
    run_id = torch.load(run_dir / "checkpoint.pt", weights_only=False)["run_id"]
    assert one_error_line(capsys) == (
        f"error: hydra.run.dir: '{run_dir}' holds another run's checkpoint (MLflow run {run_id});"
        f" train in another folder, or resume={run_dir / 'checkpoint.pt'}"
    )
    assert (run_dir / "checkpoint.pt").read_bytes() == before


def test_a_folder_with_an_unlogged_runs_checkpoint_is_refused_without_a_run_id(tmp_path):
    # A logger=none run's checkpoint has no MLflow run id: the line said "of run None".
    torch.save({key: None for key in TRAINING_KEYS}, tmp_path / "checkpoint.pt")
    with pytest.raises(UsvConfigError) as refused:
        training.claim(compose(["logger=none"]), tmp_path, [])
    assert str(refused.value) == (
        f"hydra.run.dir: '{tmp_path}' holds another run's checkpoint (not logged to MLflow);"
        f" train in another folder, or resume={tmp_path / 'checkpoint.pt'}"
    )


# ------------------------------------------------------------------ 3. killed runs
def test_kill_9_then_resume_logs_no_step_twice_and_a_live_run_is_not_resumed(
    tmp_path, monkeypatch, capsys
):
    store, run_dir = tmp_path / "store", tmp_path / "run"
    train = [sys.executable, "-m", "usv_rl.apps.train", "algo=ddpg_smoke", *QUICK]
    train += ["budget.total_frames=1000000", "budget.checkpoint_every=2"]
    train += [f"logger.store_dir={store}", f"hydra.run.dir={run_dir}"]
    proc = subprocess.Popen(train, cwd=tmp_path, env=sandbox_env(tmp_path), stderr=subprocess.PIPE)
    checkpoint, deadline = run_dir / "checkpoint.pt", time.time() + 240
    while time.time() < deadline:
        if (
            checkpoint.exists()
            and torch.load(checkpoint, weights_only=False)["counters"]["iteration"] >= 4
        ):
            break
        time.sleep(0.5)
    resume = [f"resume={checkpoint}", f"logger.store_dir={store}"]
    in_use = f"is in use by a training that is still running (process {proc.pid})"
    assert run_in_process(monkeypatch, tmp_path, "train", *resume) == 2  # it is still training
    assert in_use in one_error_line(capsys)
    beside = ["algo=a2c_smoke", "logger=none", f"hydra.run.dir={run_dir}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *beside) == 2  # its folder is taken
    assert in_use in one_error_line(capsys)
    assert (run_dir / "config.yaml").is_file()  # and the refused run left it as it was
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    client, run = only_run(store)
    assert run.info.status == "RUNNING"  # nobody could end it
    frames = torch.load(checkpoint, weights_only=False)["counters"]["frames"]
    logged = [m.step for m in client.get_metric_history(run.info.run_id, "frames")]
    assert max(logged) <= frames  # metrics go out after the checkpoint that holds them
    more = [*resume, f"budget.total_frames={frames + 512}", f"hydra.run.dir={tmp_path / 'b'}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *more) == 0
    run = client.get_run(run.info.run_id)
    assert run.info.status == "FINISHED" and STALE_TAG in run.data.tags
    steps = [m.step for m in client.get_metric_history(run.info.run_id, "frames")]
    assert steps == list(range(256, frames + 512 + 1, 256))  # each step once, none missing


def stop_in_third_learn(monkeypatch: pytest.MonkeyPatch, stop) -> None:
    """train()'s agent calls ``stop()`` at the start of its third learning step."""
    make_agent = training.make_agent

    def interrupted_agent(cfg_algo, env):
        agent = make_agent(cfg_algo, env)
        learn, calls = agent.learn, []

        def learn_then_stop(batch, frames):
            calls.append(frames)
            if len(calls) == 3:
                stop()
            return learn(batch, frames)

        agent.learn = learn_then_stop
        return agent

    monkeypatch.setattr(training, "make_agent", interrupted_agent)


@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_saves_what_finished_and_marks_the_run_killed(tmp_path, monkeypatch, stop):
    """The third batch's learning is cut by the signal (Ctrl-C is SIGINT): the checkpoint holds
    two iterations, MLflow their metrics, and the run is KILLED."""
    stop_in_third_learn(monkeypatch, lambda: os.kill(os.getpid(), getattr(signal, stop)))
    store = tmp_path / "store"
    cfg = compose(["algo=a2c_smoke", *QUICK, f"logger.store_dir={store}"])
    before = signal.getsignal(signal.SIGHUP)  # SIG_IGN under nohup, else SIG_DFL
    # Ctrl-C at a terminal meets Python's own SIGINT handler; a shell's background job starts
    # with SIGINT ignored, which this test must not depend on
    sigint = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(SystemExit) as stopped:
            training.train(cfg, tmp_path / "run")
    finally:
        signal.signal(signal.SIGINT, sigint)
    assert stopped.value.code == 130
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert state["counters"]["iteration"] == 2 and state["counters"]["frames"] == 512
    client, run = only_run(store)
    assert run.info.status == "KILLED"
    assert [m.step for m in client.get_metric_history(run.info.run_id, "frames")] == [256, 512]
    assert signal.getsignal(signal.SIGHUP) is before  # handlers restored


def test_a_stop_that_a_library_turns_into_another_error_still_marks_the_run_killed(
    tmp_path, monkeypatch
):
    """tensordict 0.14.3 turns a KeyboardInterrupt raised inside ``to_module`` (DDPG's loss)
    into a RuntimeError on its way out; the stop is still a stop: exit 130, the iterations that
    finished in the checkpoint, the run KILLED. Before, it was FAILED with a traceback."""

    def interrupt_turned_into_another_error():
        try:
            raise KeyboardInterrupt("signal 15")
        except KeyboardInterrupt:  # what tensordict's context manager does with it
            raise RuntimeError("Converting a tensordict to boolean value") from None

    stop_in_third_learn(monkeypatch, interrupt_turned_into_another_error)
    store = tmp_path / "store"
    cfg = compose(["algo=a2c_smoke", *QUICK, f"logger.store_dir={store}"])
    with pytest.raises(SystemExit) as stopped:
        training.train(cfg, tmp_path / "run")
    assert stopped.value.code == 130
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert state["counters"]["iteration"] == 2
    _, run = only_run(store)
    assert run.info.status == "KILLED"


# ------------------------------------------------------------------ 4. the env never breaks
@pytest.mark.parametrize(
    "overrides",
    [[], ["env.speed_control=true"], ["+experiment=dynamic_disturbed", "env.speed_control=true"]],
)
def test_a_non_finite_action_is_the_zero_command_and_counted(overrides):
    env = make_env(compose(overrides), batch_size=2)
    td = env.reset()
    actions = ([math.nan, 0.0], [0.0, math.inf]), ([0.3, -math.inf], [0.0, 1.0])
    for pair in actions:
        td["action"] = torch.tensor(pair)
        td = env.step(td)["next"]
        for key in ("observation", "reward", "position", "heading", "path_length_m"):
            assert torch.isfinite(td[key].float()).all(), key
    assert td["invalid_actions"].tolist() == [2, 1]
    zero = make_env(compose(overrides), batch_size=2)
    ztd = zero.reset()
    ztd["action"] = torch.zeros(2, 2)
    first = make_env(compose(overrides), batch_size=2)
    ftd = first.reset()
    ftd["action"] = torch.tensor(actions[0])
    assert torch.equal(first.step(ftd)["next", "position"], zero.step(ztd)["next", "position"])


def test_the_gymnasium_view_and_discrete_actions_follow_the_same_rule():
    import gymnasium

    env = gymnasium.make("usv_rl/USV-v0")
    env.reset(seed=0)
    obs, reward, _, _, info = env.step([math.nan, 0.0])
    assert math.isfinite(reward) and all(math.isfinite(v) for v in obs)
    assert info["invalid_actions"] == 1
    discrete = make_env(compose(["env=discrete5"]), batch_size=3)
    td = discrete.reset()
    td["action"] = torch.tensor([7, -1, 2])
    with pytest.raises(ValueError, match=r"^action: \[7, -1\] not in 0..4"):
        discrete.step(td)


# ------------------------------------------------------------------ 5. every setting checked
def schema_fields():
    """(schema, field name, range) of every numeric field of every schema, nested ones too."""
    seen, todo, found = set(), [*SCHEMAS.values(), *ALGO_SCHEMAS.values()], []
    while todo:
        schema = todo.pop()
        if schema in seen:
            continue
        seen.add(schema)
        hints = typing.get_type_hints(schema)
        for f in dataclasses.fields(schema):
            kinds = {hints[f.name], *typing.get_args(hints[f.name])}
            kinds |= {arg for kind in kinds for arg in typing.get_args(kind)}
            todo += [k for k in kinds if dataclasses.is_dataclass(k)]
            if kinds & {int, float} and bool not in kinds:
                found.append((schema, f.name, f.metadata.get("range")))
    return found


FIELDS = schema_fields()


def test_every_numeric_field_states_its_range():
    assert len(FIELDS) > 100
    assert [f"{s.__name__}.{n}" for s, n, r in FIELDS if not isinstance(r, Range)] == []


def out_of_range(bounds: Range) -> float:
    for value in (bounds.gt, bounds.ge, bounds.lt, bounds.le):
        if value is not None:
            return value - 1 if value in (bounds.gt, bounds.ge) else value + 1
    return math.inf


@pytest.mark.parametrize(
    ("schema", "name", "bounds"), FIELDS, ids=[f"{s.__name__}.{n}" for s, n, _ in FIELDS]
)
def test_each_numeric_field_refuses_nan_and_out_of_range(schema, name, bounds):
    default = getattr(schema(**_required(schema)), name)
    for bad in (math.nan, out_of_range(bounds)):
        value = [bad, bad] if isinstance(default, list) else bad
        with pytest.raises(UsvConfigError, match=rf"\b{name}(\[0\])?: "):
            schema(**{**_required(schema), name: value})


def _required(schema) -> dict:
    """Values for the fields a schema has no default for (the evaluate checkpoint)."""
    return {
        f.name: "c.pt"
        for f in dataclasses.fields(schema)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    }


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("budget.checkpoint_every=0", "budget.checkpoint_every: 0 must be >= 1"),
        ("budget.threads=-1", "budget.threads: -1 must be >= 0"),
        ("env.max_steps=0", "env.max_steps: 0 must be >= 1"),
        ("algo.num_envs=0", "algo.num_envs: 0 must be >= 1"),
        ("seed=-1", "seed: -1 must be in [0, 4294967295]"),
        ("seed=8589934592", "seed: 8589934592 must be in [0, 4294967295]"),
        ("map.seed=-1", "map.seed: -1 must be in"),
        ("env.max_range_cells=nan", "env.max_range_cells: nan must be > 0"),
        ("algo.actor_lr=inf", "algo.actor_lr: inf must be > 0"),
        ("reward.goal=nan", "reward.goal: nan must be finite"),
        ("budget.eval_episodes=0", "budget.eval_episodes: 0 must be >= 1"),
        ("budget.total_frames=-5", "budget.total_frames: -5 must be >= 1"),
        ("env.goal_radius_cells=-1", "env.goal_radius_cells: -1.0 must be >= 0"),
        ("env.turn_threshold_deg=nan", "env.turn_threshold_deg: nan must be in [0, 180]"),
        ("budget.eval_every=-1", "budget.eval_every: -1 must be >= 0"),
    ],
)
def test_the_settings_that_once_crashed_are_one_line_before_any_work(
    override, expected, tmp_path, monkeypatch, capsys
):
    assert run_in_process(monkeypatch, tmp_path, "train", override, "logger=none") == 2
    assert one_error_line(capsys).startswith(f"error: {expected}")
    assert not [path for path in tmp_path.rglob("*") if path.is_file()]


# ------------------------------------------------------------------ 6. bad checkpoints
@pytest.fixture
def foreign_checkpoints(tmp_path) -> dict[str, Path]:
    foreign, truncated = tmp_path / "foreign.pt", tmp_path / "truncated.pt"
    torch.save({"weights": [1, 2, 3]}, foreign)
    truncated.write_bytes(b"PK\x03\x04 not really a zip")
    return {"foreign": foreign, "truncated": truncated}


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("algo=ddpg", "algo: the checkpoint's own agent is evaluated; drop 'algo=ddpg'"),
        ("env.n_rays=8", "holds an agent that does not fit this config"),
        ("foreign", "is not a usv-rl training checkpoint (no 'agent')"),
        ("truncated", "is not a usv-rl checkpoint"),
        ("out", "out: "),
    ],
)
def test_usv_evaluate_refuses_a_checkpoint_it_cannot_score(
    harbor_a2c, foreign_checkpoints, tmp_path, monkeypatch, capsys, case, expected
):
    _, run_dir = harbor_a2c
    checkpoint = foreign_checkpoints.get(case, run_dir / "checkpoint.pt")
    args = [f"checkpoint={checkpoint}", "episodes=1"]
    args += [case] if "=" in case else [f"out={tmp_path}"] if case == "out" else []
    assert run_in_process(monkeypatch, tmp_path, "evaluate", *args) == 2
    line = one_error_line(capsys)
    assert expected in line, line
    assert not (run_dir / "eval_checkpoint.json").exists()


@pytest.mark.parametrize("case", ["foreign", "truncated"])
def test_resume_refuses_a_file_that_is_no_training_checkpoint(
    foreign_checkpoints, tmp_path, monkeypatch, capsys, case
):
    args = [f"resume={foreign_checkpoints[case]}", "logger=none"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 2
    assert f"checkpoint: '{foreign_checkpoints[case]}' is not a usv-rl" in one_error_line(capsys)


# ------------------------------------------------------------------ 7. limits
def map_file(tmp_path: Path, **changes) -> Path:
    data = {"size": [64, 64], "cell_size_m": 5.0, "start": [5, 5], "goal": [50, 50]}
    path = tmp_path / "m.json"
    path.write_text(json.dumps({**data, "obstacles": [], **changes}))
    return path


def test_map_limits_and_unreadable_files_are_one_line(tmp_path):
    with pytest.raises(
        UsvConfigError, match=rf"^map.size\[0\]: 100000 cells is more than the {MAX_SIDE_CELLS}"
    ):
        load_map(map_file(tmp_path, size=[100000, 100000]), clearance_cells=1.0)
    many = [[i % 60, 10, i % 60 + 0.5, 10.5] for i in range(MAX_OBSTACLES + 1)]
    with pytest.raises(UsvConfigError, match=rf"^map.obstacles: {MAX_OBSTACLES + 1} rectangles"):
        load_map(map_file(tmp_path, obstacles=many), clearance_cells=1.0)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: Kiel-Förde\n".encode("latin-1"))
    with pytest.raises(UsvConfigError, match=r"^map.path: '.*latin.yaml' is not UTF-8 text"):
        load_map(latin, clearance_cells=1.0)
    folder = tmp_path / "maps.json"
    folder.mkdir()
    with pytest.raises(UsvConfigError, match=r"^map.path: '.*maps.json' is a folder"):
        load_map(folder, clearance_cells=1.0)
    with pytest.raises(UsvConfigError, match=r"^map.size\[0\]: 100000 must be in \[1, 2048\]"):
        compose(["map.size=[100000,100000]"])


def test_result_files_are_strict_json(tmp_path):
    path = write_json({"a": math.inf, "b": [-math.inf, math.nan, 1.5]}, tmp_path / "r.json")
    assert json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(c)) == {
        "a": None,
        "b": [None, None, 1.5],
    }


def test_an_unreachable_tracking_server_fails_in_seconds(tmp_path, monkeypatch, capsys):
    start = time.perf_counter()
    args = ["algo=a2c_smoke", *QUICK, "logger.tracking_uri=http://127.0.0.1:9"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 2
    assert time.perf_counter() - start < 30
    assert "logger.tracking_uri: no MLflow server answers at http://127.0.0.1:9" in (
        one_error_line(capsys)
    )


# ------------------------------------------------------------------ 8. an installable package
def test_the_wheel_carries_its_configs_and_runs_outside_the_checkout(tmp_path):
    wheels, venv, outside = tmp_path / "wheels", tmp_path / "venv", tmp_path / "outside"
    source = tmp_path / "source"  # setuptools builds in the source tree: a copy of it
    shutil.copytree(REPO / "usv_rl", source / "usv_rl", symlinks=True)
    shutil.copytree(REPO / "conf", source / "conf")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    build = [*pip, "wheel", "--no-deps", "--no-build-isolation", str(source), "-w", str(wheels)]
    subprocess.run(build, check=True, cwd=tmp_path, capture_output=True, timeout=300)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    site = next((venv / "lib").glob("python*/site-packages"))
    here = next(p for p in sys.path if p.endswith("site-packages") and "torch" in os.listdir(p))
    (site / "_test_venv.pth").write_text(here + "\n")  # torch & co. from the test venv
    (wheel,) = wheels.glob("usv_rl-*.whl")
    install = [*pip, "--python", str(venv / "bin" / "python"), "install", "--no-deps", str(wheel)]
    subprocess.run(install, check=True, capture_output=True, timeout=300)
    outside.mkdir()
    env = {k: v for k, v in sandbox_env(tmp_path).items() if k != "PYTHONPATH"}
    shown = subprocess.run(
        [str(venv / "bin" / "usv-train"), "--cfg", "job", "map=harbor"],
        cwd=outside,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert shown.returncode == 0, shown.stderr[-2000:]  # it found its conf/ in the wheel
    assert yaml.safe_load(shown.stdout)["map"]["name"] == "harbor"
    assert (site / "usv_rl" / "conf" / "algo" / "ddpg.yaml").is_file()


# ------------------------------------------------------------------ 9. what a user meets
def test_the_notebooks_headless_command_is_installed():
    import nbformat

    nb = nbformat.read(REPO / "notebooks" / "compare_runs.ipynb", as_version=4)
    (command,) = [line for c in nb.cells for line in c.source.splitlines() if "execute" in line]
    program = next(word for word in command.split() if "jupyter" in word)
    assert (REPO / program).is_file() or Path(sys.executable).with_name("jupyter").is_file()
    subcommand = command.split(program, 1)[1].split()[0]
    assert Path(sys.executable).with_name(f"jupyter-{subcommand}").is_file()


def test_a_run_folder_holds_no_empty_log(harbor_a2c):
    _, run_dir = harbor_a2c
    assert not [p for p in run_dir.rglob("*.log") if p.stat().st_size == 0]


def test_one_run_resumed_from_two_folders_at_once_is_refused(
    harbor_a2c, tmp_path, monkeypatch, capsys
):
    """A copy of the checkpoint in another folder is still that MLflow run: while one process
    holds the run (its lock beside the store), a resume from the copy is refused."""
    from usv_rl.checkpoint import RunLock
    from usv_rl.tracking import LoggerConfig, run_lock_path

    store, run_dir = harbor_a2c
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(run_dir / "checkpoint.pt", copy / "checkpoint.pt")
    run_id = torch.load(copy / "checkpoint.pt", weights_only=False)["run_id"]
    held = RunLock(run_lock_path(LoggerConfig(store_dir=str(store)), run_id))
    held.acquire("test")
    try:
        args = [f"resume={copy / 'checkpoint.pt'}", f"logger.store_dir={store}"]
        assert run_in_process(monkeypatch, tmp_path, "train", *args) == 2
    finally:
        held.release()
    assert f"resume: MLflow run {run_id} is in use by a training" in one_error_line(capsys)


@pytest.mark.parametrize(("status", "answers"), [(200, True), (401, True), (404, False)])
def test_the_server_check_knows_a_server_that_wants_credentials(status, answers):
    import http.server
    import threading

    from usv_rl.tracking import _check_server

    class Health(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            self.send_response(status)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Health)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        uri = f"http://127.0.0.1:{server.server_port}"
        if answers:
            _check_server(uri)
        else:
            with pytest.raises(UsvConfigError, match="answers, but not as an MLflow server"):
                _check_server(uri)
    finally:
        server.shutdown()
