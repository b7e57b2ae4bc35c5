"""erg campaign: episodes from (spec, seed, index) alone, on any executor; resumable;
the worst episodes replay bit for bit through erg simulate's own path."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from erg import cli
from erg.campaign import episode_scenario, episode_text, load_spec, parse_spec, run_campaign
from erg.campaign import executors
from erg.campaign.episode import contact, flatten
from erg.scenarios import load
from erg.sim import simulate

# Tiny episodes: the point is the plumbing, not the arm's behaviour.
TINY = {"campaign": {"duration": [0.3, 0.4]}}
EPISODES = 4

# Wall-clock quantities differ from run to run; everything else must not.
def _deterministic(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "wall_time" and not k.startswith("step_time.")}


def _rows(out) -> list[dict]:
    rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    return [_deterministic(r) for r in sorted(rows, key=lambda r: r["index"])]


@pytest.fixture(scope="module")
def spec():
    return parse_spec(TINY)


@pytest.fixture(scope="module")
def two_workers(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("two")
    summary = run_campaign(spec, EPISODES, out, seed=7, workers=2, worst_count=2)
    return out, summary


def test_one_and_two_workers_give_the_same_rows(spec, two_workers, tmp_path):
    out, summary = two_workers
    run_campaign(spec, EPISODES, tmp_path, seed=7, workers=1, worst_count=2)
    rows = _rows(out)
    assert [r["index"] for r in rows] == list(range(EPISODES))
    assert rows == _rows(tmp_path)
    # Different episodes are different draws, and another seed gives other episodes.
    assert len({json.dumps(r["classes.obstacles.worst_margin"]) for r in rows}) == EPISODES
    assert episode_text(spec, 8, 0)[0] != episode_text(spec, 7, 0)[0]


def test_outputs(two_workers):
    out, summary = two_workers
    saved = json.loads((out / "summary.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    assert summary["episodes"] == EPISODES
    assert set(summary["violations"]["by_class"]) >= {"torque", "obstacles", "humans", "self_collision"}
    assert 0.0 <= summary["reach_rate"] <= 1.0
    row = _rows(out)[0]
    # Every metric of metrics.json is a column.
    for key in ("classes.torque.worst_margin", "classes.obstacles.violations", "target.met",
                "halts.count", "violations", "engine", "ticks", "contact.time"):
        assert key in row
    assert sorted(p.name for p in out.glob("hist_*.png"))
    worst = sorted((out / "worst").glob("episode-*.toml"))
    assert [p.stem for p in worst] == [f"episode-{i:06d}" for i in summary["worst"]]
    assert len(worst) >= 2
    pa = pytest.importorskip("pyarrow.parquet")
    table = pa.read_table(out / "rows.parquet")
    assert table.num_rows == EPISODES
    assert table.column("index").to_pylist() == list(range(EPISODES))


def test_a_written_episode_replays_bit_for_bit(spec, two_workers):
    out, summary = two_workers
    index = summary["worst"][0]
    path = out / "worst" / f"episode-{index:06d}.toml"
    replay = simulate(load(path))  # what `erg simulate FILE` runs
    row = next(r for r in _rows(out) if r["index"] == index)
    metrics = _deterministic(flatten(replay.metrics))
    assert {k: v for k, v in metrics.items() if k != "source"} == \
        {k: row[k] for k in metrics if k != "source"}
    # The trajectory too: the campaign's own path (text drawn, parsed) against the file.
    original = simulate(episode_scenario(episode_text(spec, 7, index)[0], index))
    for key in ("q", "dq", "q_v", "tau", "tau_applied", "delta", "min_obstacle_distance"):
        assert np.array_equal(original.log[key], replay.log[key]), key


def test_an_interrupted_campaign_continues_where_it_stopped(spec, two_workers, tmp_path, monkeypatch):
    out, _ = two_workers

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, EPISODES, tmp_path, seed=7, workers=1, progress=stop_after_two)
    assert [r["index"] for r in _rows(tmp_path)] == [0, 1]
    # A line cut short by the interruption is dropped, and its episode run again.
    with (tmp_path / "rows.jsonl").open("a") as f:
        f.write('{"index": 2, "seed": 7, "cl')

    ran = []
    real = executors.run_episode
    monkeypatch.setattr(executors, "run_episode", lambda s, seed, i: ran.append(i) or real(s, seed, i))
    run_campaign(spec, EPISODES, tmp_path, seed=7, workers=1)
    assert ran == [2, 3]
    assert _rows(tmp_path) == _rows(out)
    # Another seed (or spec) in the same folder is refused, not mixed in.
    with pytest.raises(ValueError, match="another spec or seed"):
        run_campaign(spec, EPISODES, tmp_path, seed=8, workers=1)


def test_ray_runs_the_same_episodes(spec, two_workers, tmp_path):
    pytest.importorskip("ray")
    out, _ = two_workers
    run_campaign(spec, EPISODES, tmp_path, seed=7, ray="local")
    assert _rows(tmp_path) == _rows(out)


def test_cli_without_pyarrow_writes_jsonl(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    spec = tmp_path / "spec.toml"
    spec.write_text('[campaign]\nduration = 0.3\n[plant]\nengine = "pinocchio"\n[humans]\ncount = 0\n')
    code = cli.main(["campaign", str(spec), "--episodes", "2", "--workers", "1", "--out", str(tmp_path / "c")])
    assert code == 0, capsys.readouterr()
    assert len((tmp_path / "c" / "rows.jsonl").read_text().splitlines()) == 2
    assert not (tmp_path / "c" / "rows.parquet").exists()
    assert "2 episodes (pinocchio 2)" in capsys.readouterr().out


def test_an_engine_not_installed_is_left_out(monkeypatch):
    import importlib.util

    from erg.campaign.run import available_engines

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a))
    spec, missing = available_engines(load_spec())
    assert spec["plant"]["engine"] == ["pinocchio"] and missing == ["mujoco"]
    with pytest.raises(ValueError, match="not installed"):
        available_engines(parse_spec({"plant": {"engine": "mujoco"}}))


def test_contact_says_what_the_arm_was_doing():
    t = np.arange(10) * 1e-3
    log = {"t": t, "dq": np.zeros((10, 7)), "delta": np.array([1.0, 1, 0, 0, 0, 0, 0, 1, 1, 1]),
           "min_obstacle_distance": np.array([0.1, 0.1, 0.05, 0.01, 0.0, -0.01, -0.02, 0.0, 0.1, 0.1])}
    log["dq"][5, 3] = 0.002
    assert contact(log) == {"contact.time": 0.005, "contact.arm_speed": 0.002, "contact.halted_for": 0.003}
    log["min_obstacle_distance"][:] = 0.1
    assert contact(log)["contact.time"] is None


def test_summary_says_which_contacts_the_guarantee_covers():
    """A contact with Δ = 0 from the first tick (started outside the safe set) or after a
    halt of at least the horizon is beyond the guarantee; any other is the governor's."""
    from erg.campaign.results import _violations
    from erg.metrics import CLASSES

    def row(index, time=None, halted_for=None, speed=0.0):
        r = {"index": index, "violations": int(time is not None), "contact.time": time,
             "contact.halted_for": halted_for, "contact.arm_speed": speed}
        return r | {f"classes.{name}.violations": int(time is not None and name == "obstacles") for name in CLASSES}

    rows = [row(0), row(1, 0.3, 0.3), row(2, 1.9, 0.6, 0.05), row(3, 1.0, 0.2), row(4, 1.0, 0.0, 0.4)]
    c = _violations(rows, 0.5)["contacts"]
    assert (c["episodes"], c["halted_from_start"], c["halted_beyond_horizon"], c["unexplained"]) == (4, 1, 1, [3, 4])
    assert c["arm_moving"] == [2, 4] and c["arm_at_rest_after_halt"] == 2
    assert _violations(rows, 0.1)["contacts"]["unexplained"] == [4]  # a shorter horizon covers less


@pytest.mark.parametrize("text, message", [
    ("[plant]\nviscus = 0.1\n", "did you mean 'viscous'"),
    ("[plant]\nviscous = [0.2, 0.1]\n", "plant.viscous must have lo <= hi"),
    ("[scene]\nspheres = 1.5\n", "scene.spheres must be an integer"),
    ("[targets]\npose_fraction = 2\n", r"targets.pose_fraction must be in \[0, 1\]"),
    ("[nope]\n", "unknown table 'nope'"),
])
def test_bad_specs_are_refused(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_spec(path)


def test_a_bad_plant_range_fails_before_any_episode(tmp_path):
    spec = parse_spec({"plant": {"mass_scale": 0.0}})
    with pytest.raises(ValueError, match="mass_scale"):
        run_campaign(spec, 2, tmp_path, workers=1)
    assert not (tmp_path / "rows.jsonl").exists()


def test_the_default_spec_draws_every_kind():
    spec = load_spec()
    kinds, engines, targets = set(), set(), set()
    for index in range(20):
        text, info = episode_text(spec, 0, index)
        scenario = episode_scenario(text, index)
        kinds |= {ob.kind for ob in scenario.obstacles}
        engines.add(info["engine"])
        targets.add((info["target_kind"], info["admissible"]))
        assert scenario.expect.outcome == ("reach" if info["admissible"] else "approximation")
        assert info["within_bounds"]
    assert kinds == {"wall", "sphere", "cylinder", "capsule", "box"}
    assert engines == {"pinocchio", "mujoco"}
    assert {("q", True), ("pose", True), ("q", False)} <= targets
