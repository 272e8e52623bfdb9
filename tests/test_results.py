"""Evaluation reports: schema checks with clear errors, the Pareto front, the reference paper's tables, the shipped results set."""
import json
from pathlib import Path

import numpy as np
import pytest

from mjav.results import (ResultsFormatError, load_report, load_reports, mean_of_episodes, pareto_front,
                          pooled_rates, report_from_dict, table1, table2)

from conftest import load_script

SHIPPED = Path(__file__).resolve().parent.parent / "notebooks" / "results"


def _report(**over):
    data = {"task": "audiopointgoal_sparse", "agent": "sparse_t2", "sensor_modality": "Depth (gated) + Audio + GPS",
            "task_kwargs": {"depth_period": 2}, "split": "test",
            "episodes": [{"episode": 0, "env": 0, "success": 1.0, "spl": 0.8, "depth_on_rate": 0.5, "energy_joules": 100.0},
                         {"episode": 1, "env": 1, "success": 0.0, "spl": 0.0, "depth_on_rate": 0.6, "energy_joules": 300.0}]}
    data.update(over)
    return data


def test_mean_is_recomputed_and_extra_fields_kept():
    r = report_from_dict(_report())
    assert r.metric("success") == 0.5 and r.metric("energy_joules") == 200.0
    assert np.isnan(r.metric("energy_motion"))
    assert r.task_label == "audiopointgoal_sparse (T=2)" and r.extra["split"] == "test"
    assert r.values("spl").tolist() == [0.8, 0.0]
    assert "episode" not in r.mean and "env" not in r.mean


@pytest.mark.parametrize("change, message", [
    ({"task": ""}, "'task'"),
    ({"agent": None}, "'agent'"),
    ({"episodes": []}, "non-empty"),
    ({"episodes": [{"success": 1.0}]}, "episodes\\[0\\] needs a finite number 'spl'"),
    ({"episodes": [{"success": True, "spl": 1.0}]}, "'success'"),
    ({"episodes": [{"success": 1.0, "spl": float("nan")}]}, "'spl'"),
    ({"mean": [1, 2]}, "'mean'"),
])
def test_schema_errors_name_the_key(change, message):
    with pytest.raises(ResultsFormatError, match=message):
        report_from_dict(_report(**change), "x.json")


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ResultsFormatError, match="bad.json: not valid JSON"):
        load_report(bad)
    with pytest.raises(ResultsFormatError, match="no such report"):
        load_report(tmp_path / "missing.json")
    with pytest.raises(ResultsFormatError, match="no report matches"):
        load_reports(tmp_path / "*.json.none")


def test_pareto_front():
    cost = np.array([1.0, 2.0, 2.0, 3.0, 0.5, np.nan])
    benefit = np.array([0.5, 0.9, 0.8, 0.9, 0.0, 1.0])
    # (2, 0.8) is beaten by (2, 0.9); (3, 0.9) by (2, 0.9); NaN is never on the front
    assert pareto_front(cost, benefit).tolist() == [True, True, False, False, True, False]


def test_tables_follow_the_seed_layout():
    reports = [report_from_dict(_report()), report_from_dict(_report(task="audiopointgoal_blind", agent="blind",
                                                                     sensor_modality="Audio + GPS", task_kwargs={}))]
    t1, t2 = table1(reports).splitlines(), table2(reports).splitlines()
    assert t1[0] == "| Task | Sensor modality | Success | SPL |"
    assert t1[2] == "| audiopointgoal_sparse (T=2) | Depth (gated) + Audio + GPS | 50.0% | 40.0% |"
    assert t2[0] == ("| Task | Agent | Success | SPL | depth on-rate | depth requests per action (paper's turn-on "
                     "rate) | energy (J) |")
    # a report without the counts (written before they existed): pooled rates are n/a
    assert t2[2] == "| audiopointgoal_sparse (T=2) | sparse_t2 | 50.0% | 40.0% | 55.0% / n/a | n/a / n/a | 200.0 |"
    assert "0.246" in t2[-1] and "Requests per action" in t2[-1]


def _scheduled_episodes():
    # a 3-step episode with 2 requests and a 97-step one with 3: the per-episode mean of the request
    # rate is (2/3 + 3/97) / 2 = 34.9%, pooled over all 100 actions it is 5/100 = 5%
    return [{"episode": 0, "success": 0.0, "spl": 0.0, "num_steps": 3, "depth_requests": 2,
             "depth_request_rate": 2 / 3, "num_observations": 3, "depth_on_count": 3, "depth_on_rate": 1.0},
            {"episode": 1, "success": 1.0, "spl": 0.5, "num_steps": 97, "depth_requests": 3,
             "depth_request_rate": 3 / 97, "num_observations": 97, "depth_on_count": 4, "depth_on_rate": 4 / 97}]


def test_pooled_rates_weigh_every_step():
    episodes = _scheduled_episodes()
    pooled = pooled_rates(episodes)
    assert pooled["depth_request_rate"] == pytest.approx(0.05) and pooled["depth_on_rate"] == pytest.approx(0.07)
    r = report_from_dict({"task": "audiopointgoal_scheduled", "agent": "learned", "episodes": episodes})
    assert r.metric("depth_request_rate") == pytest.approx((2 / 3 + 3 / 97) / 2)
    assert r.pooled("depth_request_rate") == pytest.approx(0.05)
    assert table2([r]).splitlines()[2] == ("| audiopointgoal_scheduled | learned | 50.0% | 25.0% | 52.1% / 7.0% | "
                                           "34.9% / 5.0% | n/a |")
    # one episode without its counts makes the pooled rate unknown rather than wrong
    del episodes[1]["depth_requests"]
    assert np.isnan(pooled_rates(episodes)["depth_request_rate"])


def test_a_train_eval_report_loads(tmp_path):
    eval_mod = pytest.importorskip("mjav.rl.evaluation")
    episodes = _report()["episodes"]
    report = {"task": "audiopointgoal", "agent": "audiopointgoal", "checkpoint": "run/model_3.pt", "split": "test",
              "num_episodes": 2, "deterministic": False, "sensor_modality": eval_mod.sensor_modality(["depth", "pointgoal"]),
              "mean": eval_mod.mean_metrics(episodes), "episodes": episodes}
    (tmp_path / "eval_test.json").write_text(json.dumps(report))
    r = load_report(tmp_path / "eval_test.json")
    assert r.sensor_modality == "Depth + GPS" and r.metric("spl") == pytest.approx(0.4)


def test_shipped_results_are_consistent():
    reports = load_reports(SHIPPED / "*.json")
    assert len(reports) >= 6
    for r in reports:
        assert len(r.episodes) == r.extra["num_episodes"] >= 10
        recomputed = mean_of_episodes(r.episodes)
        for key in ("success", "spl", "energy_joules"):
            assert r.metric(key) == pytest.approx(recomputed[key])
        ids = [e["episode_id"] for e in r.episodes]
        assert ids == [e["episode_id"] for e in reports[0].episodes]  # every pair ran the same episodes


def test_the_readme_energy_sentence_is_the_shipped_scripted_results():
    """README's sentence on what depth every 5th / 2nd step saves quotes the shipped stumbling-oracle reports
    (rounded to the joule): regenerated results without the sentence moved fail here (it once quoted a
    scene generator's older figures)."""
    import re

    readme = " ".join((SHIPPED.parent.parent / "README.md").read_text().split())
    mean = {t: json.loads((SHIPPED / f"audiopointgoal{t}_stumbling.json").read_text())["mean"]
            for t in ("", "_sparse_t5", "_sparse_t2")}
    found = re.search(r"motion ([\d,]+) J of ([\d,]+) J for the stumbling oracle.*?depth every 5th step saves ~(\d+) J "
                      r"\(([\d.]+)%\): the depth camera's own share falls from ~(\d+) J to ~(\d+) J\. "
                      r"Depth every 2nd step saves only ~(\d+) J", readme)
    assert found is not None, "README.md lost its sentence on the stumbling oracle's energy"
    always, t5, t2 = mean[""], mean["_sparse_t5"], mean["_sparse_t2"]
    saved5 = always["energy_joules"] - t5["energy_joules"]
    want = (f"{always['energy_motion']:,.0f}", f"{always['energy_joules']:,.0f}", f"{saved5:.0f}",
            f"{100 * saved5 / always['energy_joules']:.1f}", f"{always['energy_depth']:.0f}", f"{t5['energy_depth']:.0f}",
            f"{always['energy_joules'] - t2['energy_joules']:.0f}")
    assert found.groups() == want, f"README.md quotes {found.groups()}; notebooks/results say {want}"


def test_shipped_results_match_the_current_code():
    """Rerun the first episodes of one shipped pair: a change that moves the numbers fails here until
    ``python scripts/regenerate.py --only notebook-results`` is rerun and committed."""
    script = load_script("make_notebook_results")
    shipped = json.loads((SHIPPED / "pointgoal_stumbling.json").read_text())
    fresh = script.run("pointgoal_stumbling", shipped["scene"], 3, shipped["split"], 0)
    for old, new in zip(shipped["episodes"][:3], fresh["episodes"]):
        assert new["episode_id"] == old["episode_id"]
        for key in ("success", "spl", "num_steps", "collisions", "path_length", "energy_joules", "energy_motion",
                    "energy_sensing", "energy_compute"):
            assert new[key] == pytest.approx(old[key], rel=1e-3, abs=1e-6), (
                f"{key} of {old['episode_id']} moved from the shipped {old[key]} to {new[key]}: "
                f"regenerate with python scripts/regenerate.py --only notebook-results")
