"""The reference campaign's written results: the tables' code, and the shipped README files agree with the
shipped reports and curves (a result committed without its text moved fails here)."""
import json
import re

from conftest import assert_rows_fit_their_headers


def test_the_shipped_tables_have_a_cell_per_column():
    from pathlib import Path

    readme = Path(__file__).resolve().parent.parent / "docs" / "results" / "reference" / "README.md"
    assert_rows_fit_their_headers(readme.read_text())


def test_the_shipped_results_readme_is_what_the_tables_give():
    """docs/results/reference/README.md is regenerated from the shipped reports: a change to the tables'
    code (or a report) without regenerating it fails here."""
    from pathlib import Path

    from train.campaign import ORDER
    from train.reference_tables import reference_readme

    results = Path(__file__).resolve().parent.parent / "docs" / "results" / "reference"
    assert (results / "README.md").read_text() == reference_readme(results, ORDER, draw=False), (
        "docs/results/reference/README.md is stale: regenerate it with reference_readme (docs/campaign.md)")


def test_an_agent_in_training_says_so_in_the_tables(tmp_path):
    """An agent with curve points and no test evaluation is "training" at its newest point, in Table 1
    (pointgoal) and Table 2 (scheduled), not "not trained yet"; one with neither is "not trained yet" (a README that said the second of a run in progress misled)."""
    from train.campaign import ORDER
    from train.curves import write_curve
    from train.reference_tables import reference_readme

    for agent, frames in (("pointgoal", (252_000, 501_600)), ("scheduled", (252_000,))):
        write_curve(tmp_path / agent / "curve.csv", [{"frames": f, "success": 0.0, "spl": 0.0, "episodes": 100}
                                                     for f in frames])
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ")
            for line in reference_readme(tmp_path, ORDER, draw=False).splitlines() if line.startswith("| ")}
    assert rows["PointGoal"][2] == "training (501,600 frames, not evaluated yet)"
    assert rows["AudioPointGoal-Sparse, learned"][1] == "training (252,000 frames, not evaluated yet)"
    assert rows["AudioPointGoal-Blind"][2] == "not trained yet" and rows["AudioPointGoal-Sparse, naive-2"][1] == "not trained yet"


def test_the_readme_status_quotes_each_shipped_curves_newest_point():
    """README's "Where it stands" names every agent with a shipped curve and its newest val point, as the
    curve has it (success to 2 places, SPL to 3), and every shipped test evaluation's success, SPL and
    ends; a committed result without the README moved fails, and so does a stale test figure anywhere."""
    from pathlib import Path

    from train.curves import read_curve

    root = Path(__file__).resolve().parent.parent
    readme = root.joinpath("README.md").read_text()
    status = readme[readme.index("Where it stands"):]
    status = status[:status.index("\n#")]  # its paragraphs, up to the next heading
    curves = sorted((root / "docs" / "results" / "reference").glob("*/curve.csv"))
    for path in curves:
        agent, rows = path.parent.name, read_curve(path)
        if not rows:
            continue
        newest = max(rows, key=lambda r: int(r["frames"]))
        frames = int(newest["frames"])
        want = (f"val success {float(newest['success']):.2f}, SPL {float(newest['spl']):.3f} at "
                f"{frames:,} frames")
        found = re.search(rf"`{agent}`.*?(val\s+success\s+[\d.]+,\s+SPL\s+[\d.]+\s+at\s+[\d,]+\s+frames)", status, re.S)
        assert found is not None, f"README.md 'Where it stands' does not quote {agent}'s curve: add '{want}'"
        quoted = " ".join(found.group(1).split())
        assert quoted == want, f"README.md 'Where it stands' quotes {quoted!r} for {agent}; {path} says '{want}'"
    # and every shipped test evaluation: its success and SPL, and how its episodes ended (scripts/stop_distances.py)
    from conftest import load_script

    stops = load_script("stop_distances")
    shipped: set[str] = set()
    for path in sorted((root / "docs" / "results" / "reference").glob("*/eval_test.json")):
        agent, report = path.parent.name, json.loads(path.read_text())
        m, ended = report["mean"], stops.summary(report, 0.2, 500)
        want = (f"test success {m['success']:.3f}, SPL {m['spl']:.3f} at {report['frames']:,} frames",
                f"{ended['near_miss']} of the {ended['episodes']:,} episodes stop 0.2-0.3 m",
                f"{ended['farther']} farther, {ended['out_of_steps']} run out of steps")
        flat = " ".join(status[status.index(f"`{agent}`"):].split())
        for phrase in want:
            assert phrase in flat, f"README.md 'Where it stands' does not quote {agent}'s {path}: add '{phrase}'"
        shipped.add(want[0])
    # and no other test figure anywhere in the README (the headline quotes them too)
    for phrase in re.findall(r"test success [\d.]+, SPL [\d.]+ at [\d,]+ frames", " ".join(readme.split())):
        assert phrase in shipped, f"README.md quotes '{phrase}', which no shipped eval_test.json gives ({sorted(shipped)})"


def test_the_docs_quote_the_scripted_baselines_as_shipped():
    """Every ``baselines/<name>.json`` figure README.md and docs/campaign.md quote is that file's success and
    SPL (with its intervals where quoted), and its count of episodes out of steps where the next sentence
    gives one."""
    from pathlib import Path

    from conftest import load_script
    from train.reference_tables import _ci

    stops = load_script("stop_distances")
    root = Path(__file__).resolve().parent.parent
    for doc in ("README.md", "docs/campaign.md"):
        text = " ".join(root.joinpath(doc).read_text().split())
        quotes = re.findall(r"`baselines/(\w+)\.json`: success ([\d.]+(?: \[[\d., ]+\])?), SPL ([\d.]+(?: \["
                            r"[\d., ]+\])?)([^.]*\.[^.]*)", text)
        assert quotes, f"{doc} quotes no scripted baseline"
        for name, success, spl, after in quotes:
            report = json.loads((root / "docs/results/reference/baselines" / f"{name}.json").read_text())
            shipped = [_ci(report, k) if "[" in quoted else f"{report['mean'][k]:.3f}"
                       for k, quoted in (("success", success), ("spl", spl))]
            assert [success, spl] == shipped, f"{doc} quotes {name} as {success}, {spl}; the file gives {shipped}"
            out = re.search(r"out of steps in (\d+)", after)
            if out:
                assert int(out[1]) == stops.summary(report, 0.2, 500)["out_of_steps"], f"{doc}: {name} out of steps"


def test_the_goal_section_prices_depth_never_on_and_compares_per_step(tmp_path):
    """Against the goal: each scheduling agent's SPL gap and sensing + compute saving per episode and per
    step, and the floor depth never on leaves on the always-on agent's episodes (camera at standby)."""
    from mjav.energy import EnergyProfile
    from train.reference_tables import reference_readme

    depth = EnergyProfile.default().sensors["depth"]
    on = [{"spl": 0.5, "success": 1.0, "num_steps": 10, "energy_sensing": 12.0, "energy_compute": 30.0,
           "energy_depth": 10.0, "energy_joules": 100.0, "energy_motion": 58.0}] * 2
    scheduled = [{**on[0], "spl": 0.46, "num_steps": 5, "energy_sensing": 3.0, "energy_compute": 15.0,
                  "energy_depth": 1.0, "depth_request_rate": 0.2, "depth_requests": 1}] * 2
    for agent, eps in (("audiopointgoal", on), ("scheduled", scheduled)):
        (tmp_path / agent).mkdir()
        (tmp_path / agent / "eval_test.json").write_text(json.dumps(
            {"frames": 64, "episodes": eps, "mean": {k: v for k, v in eps[0].items() if isinstance(v, float)}}))
    text = reference_readme(tmp_path, ("audiopointgoal", "scheduled"))
    assert_rows_fit_their_headers(text)
    # 18 J against 42 J per episode (57.1% less); 3.6 J against 4.2 J per step (14.3% less); 0.2 requests per step
    assert "| AudioPointGoal-Sparse, learned | -0.040 | 0.200 (0.200) | 18.0 (57.1%) | 3.600 (14.3%) |" in text
    floor = 42.0 - 10.0 * (1 - depth.off_power_w / depth.power_w)
    assert f"depth never on would leave {floor:.1f} J, {1 - floor / 42.0:.1%} less" in text


def test_the_readme_headline_lists_every_shipped_agent_as_evaluated():
    """The headline table of README.md has one row per shipped test evaluation, with its success and SPL."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    readme = root.joinpath("README.md").read_text()
    block = readme[readme.index("**Held-out results so far**"):]
    rows = [line for line in block[:block.index("\n\n", block.index("| agent |"))].splitlines()
            if line.startswith("|") and not line.startswith(("| agent", "|---"))]
    quoted = sorted((row.split(" | ")[1], row.split(" | ")[2]) for row in rows)
    shipped = sorted((f"{r['mean']['success']:.3f}", f"{r['mean']['spl']:.3f}") for r in
                     (json.loads(p.read_text()) for p in (root / "docs/results/reference").glob("*/eval_test.json")))
    assert quoted == shipped, f"README.md's headline quotes (success, SPL) {quoted}; the shipped evaluations give {shipped}"
