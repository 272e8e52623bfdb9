"""Both notebooks run headless end to end (nbclient, kernel ``python3``); a failing cell fails the test."""
import ast
import shutil
import sys
from pathlib import Path

import pytest

from conftest import load_script

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
#: the audio agents' toy acoustics: a coarse receiver lattice and 2 goals (sound sources) bake room_0 in seconds
AUDIO_TOY = ["env.task_kwargs.receiver_spacing=1.5", "env.task_kwargs.num_goals=2"]


def _load_runner():
    """``scripts/run_notebooks.py``: the one place that knows how to execute a notebook headless."""
    return load_script("run_notebooks")


@pytest.fixture(scope="module")
def runner():
    return _load_runner()


def _run(name: str, runner):
    return runner.execute(name)


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", ""))
            out.extend(str(v) for k, v in o.get("data", {}).items() if k.startswith("text/"))
    return "\n".join(out)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A real reference results folder on a toy scale: the campaign's own steps train ``pointgoal`` and
    ``scheduled`` one 16-frame iteration each, evaluate them on 2 test episodes of room_0 and ship them
    (``eval_test.json``, ``policy.pt``, ``config.yaml``), then evaluate both baselines on those episodes."""
    campaign = pytest.importorskip("train.campaign")
    from test_campaign import TOY

    tmp = tmp_path_factory.mktemp("campaign")
    for agent, extra in (("pointgoal", []), ("scheduled", AUDIO_TOY)):
        c = campaign.Campaign(16, tmp / "runs", tmp / "reference", agents=(agent,), milestones=(16,), curve_every=16,
                              curve_episodes=1, test_episodes=2, overrides=TOY + extra, log=lambda line: None)
        c.advance(agent, 16)
    c.baselines()  # each on its agent's task, as the campaign does (its toy config: room_0)
    return tmp / "reference"


def test_reference_results_are_labelled_and_kept_apart_from_the_scripted(reference, tmp_path):
    from mjav.reference import episode_set, result_sets, trained_checkpoint
    from train.baselines import BASELINES

    sets = result_sets(reference=reference)
    assert [s.kind for s in sets] == ["reference", "scripted"]  # one set per episode set, the trained first
    main, scripted = sets
    assert main.labels[:2] == ["pointgoal (trained, 16 frames)", "scheduled (trained, 16 frames)"]
    assert sorted(main.labels[2:]) == sorted(f"baseline: {b.label}" for b in BASELINES.values())
    successes = [r.mean["success"] for r in main.reports[2:]]
    assert successes == sorted(successes, reverse=True)  # the scripted policies, the most successful first
    # and not by chance (ties, or the files' alphabetical order, gps_walker first): the oracle leads, random trails
    assert successes[0] > successes[-1]
    assert (main.labels[2], main.labels[-1]) == tuple(f"baseline: {BASELINES[b].label}" for b in ("oracle", "random"))
    assert [r.agent for r in main.table1] == ["pointgoal (trained, 16 frames)"]
    assert main.title == "trained agents and baselines: 2 test episodes of room_0"
    # the baselines ran the agents' own episodes (the oracle used to ignore the config's scenes)
    assert len({episode_set(r) for r in main.reports}) == 1
    assert [e["episode_id"] for e in main.reports[2].episodes] == [e["episode_id"] for e in main.reports[0].episodes]
    assert len(scripted.reports) == 10 and all(label.startswith("scripted: ") for label in scripted.labels)
    assert {episode_set(r) for r in scripted.reports} != {episode_set(main.reports[0])}
    assert scripted.title == "scripted reference points (not learned): 20 test episodes of apartment_2"
    assert trained_checkpoint("scheduled", reference) == reference / "scheduled" / "policy.pt"
    assert trained_checkpoint("constrained", reference) is None

    # no trained agents: the scripted points only; an override mixing episode sets still keeps them apart
    assert [s.kind for s in result_sets(reference=tmp_path)] == ["scripted"]
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    shutil.copy(reference / "pointgoal" / "eval_test.json", mixed / "a_trained.json")
    shutil.copy(NOTEBOOKS / "results" / "pointgoal_greedy.json", mixed / "b_scripted.json")
    shutil.copy(reference / "baselines" / "random.json", mixed / "c_random.json")
    custom = result_sets(str(mixed / "*.json"))
    assert [s.kind for s in custom] == ["custom", "custom"]
    assert [sorted(Path(r.source).name for r in s.reports) for s in custom] == [["a_trained.json", "c_random.json"],
                                                                                ["b_scripted.json"]]


def test_episode_sets_without_ids_and_frame_labels():
    import json

    from mjav.reference import agent_label, episode_set
    from mjav.results import report_from_dict

    data = json.loads((NOTEBOOKS / "results" / "pointgoal_greedy.json").read_text())
    with_ids = report_from_dict(data)
    assert episode_set(with_ids)[0] == "ids" and len(episode_set(with_ids)[1]) == 20
    data["episodes"] = [{k: v for k, v in e.items() if k != "episode_id"} for e in data["episodes"]]
    assert episode_set(report_from_dict(data)) == ("split", "test", "apartment_2", 20)  # an older report
    assert episode_set(report_from_dict({**data, "episodes": data["episodes"][:5]}))[3] == 5
    assert [agent_label("audiopointgoal", f) for f in (2_000_000, 250_000, 16)] == [
        "audiopointgoal (trained, 2.0M frames)", "audiopointgoal (trained, 250k frames)", "audiopointgoal (trained, 16 frames)"]


def test_energy_vs_spl_notebook_plots_the_trained_agents(reference, runner, tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_REFERENCE", str(reference))
    monkeypatch.setenv("MJAV_FIGURES", str(tmp_path))
    monkeypatch.delenv("MJAV_RESULTS", raising=False)
    text = _text(_run("energy_vs_spl.ipynb", runner))
    assert "No trained reference results" not in text
    assert "| pointgoal | pointgoal (trained, 16 frames) |" in text
    assert "| audiopointgoal | baseline: geodesic oracle (privileged map) |" in text
    fronts = dict(line.split(": ", 1) for line in text.splitlines() if line.startswith("Pareto-optimal"))
    assert list(fronts) == ["Pareto-optimal (reference)", "Pareto-optimal (scripted)"]  # one front per episode set
    trained_front, scripted_front = (ast.literal_eval(v) for v in fronts.values())
    assert trained_front and all(" (trained, 16 frames)" in x or "/ baseline: " in x for x in trained_front)
    assert scripted_front and all("/ scripted: " in x for x in scripted_front)
    assert (tmp_path / "energy_vs_spl.png").stat().st_size > 10_000
    assert (tmp_path / "energy_vs_spl_scripted.png").stat().st_size > 10_000


def test_sensor_scheduling_notebook_runs_the_trained_scheduler(reference, runner, monkeypatch):
    monkeypatch.setenv("MJAV_REFERENCE", str(reference))
    monkeypatch.delenv("MJAV_CHECKPOINT", raising=False)
    text = _text(_run("sensor_scheduling.ipynb", runner))
    assert "audiopointgoal_scheduled in furnished_rooms, policy scheduled (trained, 16 frames):" in text


def test_energy_vs_spl_notebook(runner, tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_FIGURES", str(tmp_path))  # leave docs/figures alone
    monkeypatch.setenv("MJAV_REFERENCE", str(tmp_path))  # no trained results: the scripted ones, as before
    monkeypatch.delenv("MJAV_RESULTS", raising=False)
    nb = _run("energy_vs_spl.ipynb", runner)
    text = _text(nb)
    assert f"No trained reference results in {tmp_path} yet" in text
    assert "| Task | Sensor modality | Success | SPL |" in text
    assert "| Task | Agent | Success | SPL | depth on-rate | depth requests per action" in text
    assert "Pareto-optimal (scripted):" in text
    assert (tmp_path / "energy_vs_spl.png").stat().st_size > 10_000


def test_sensor_scheduling_notebook(runner, tmp_path, monkeypatch):
    monkeypatch.delenv("MJAV_CHECKPOINT", raising=False)
    monkeypatch.setenv("MJAV_REFERENCE", str(tmp_path))  # no trained scheduler: the scripted one
    nb = _run("sensor_scheduling.ipynb", runner)
    text = _text(nb)
    assert "audiopointgoal_scheduled in furnished_rooms, policy scheduler (scripted stall scheduler, not learned)" in text
    images = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert images >= 3  # timeline, map, depth frames


def test_notebooks_are_committed_without_outputs():
    for path in NOTEBOOKS.glob("*.ipynb"):
        nb = nbformat.read(path, as_version=4)
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), f"{path.name} has outputs"


if sys.platform == "win32":  # pragma: no cover - the kernels' subprocesses are POSIX-tested only
    pytestmark = pytest.mark.skip("notebook execution is tested on POSIX")
