"""The reference campaign: train the paper's six agents and an energy-constrained one, evaluate them, ship results.

    python -m train.campaign --frames 4M                 # run (or continue) the whole campaign
    python -m train.campaign --frames 4M --status        # where it stands; starts nothing
    nohup python -m train.campaign --frames 4M > campaign.log 2>&1 &
    python -m train.campaign --frames 4M --handoff       # before a machine goes: runs in progress -> results

For each milestone (half the budget, then the budget) and each agent in ``ORDER``, the campaign
resumes the agent's run (or starts it), trains it to the milestone's frames in segments of
``--curve-every`` frames with a short evaluation on val episodes after each (the learning curve),
evaluates it on the test episodes, and writes the agent's results folder
(``docs/results/reference/<agent>/``): ``eval_test.json`` (with ``frames``), ``config.yaml``,
``curve.csv`` and ``policy.pt`` (the actor, fp16) with ``critic.pt`` (fp16, for resuming). After each
agent it writes ``README.md`` with both tables as far as they stand, and after the first one it
evaluates the scripted baselines (geodesic oracle, GPS walker, random policy) on the same test episodes, once.

Every step reads its state from files, so the campaign is idempotent: killed at any moment and
started again, it continues from the newest checkpoint that loads (a SIGTERM, Ctrl-C or a dead env
worker saves the last finished iteration first; a SIGKILL loses at most one save interval),
skips curve points and evaluations already written, and never repeats a finished agent. Runs live
outside the repository (``--runs-dir``, default the user cache). On a machine without the run
folders it starts each agent from its newest weights in the results folder, with a fresh optimizer, and
says so: those of its last milestone, or of a run in progress that an earlier machine handed off
(``--handoff`` writes ``<agent>/handoff/``; commit it before the machine goes). Curve points beyond the
frames training starts from measured weights that are gone; they move to ``curve_lost.csv``.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from mjav.cache import atomic_file, atomic_write_bytes
from mjav.envs.vec import EnvWorkerError
from mjav.paths import cache_dir
from mjav.rl.budget import frames_per_iteration, parse_frames, resolve_budget
from mjav.rl.config import ConfigError, build_config, load_config
from mjav.rl.interrupt import TrainingInterrupted, stop_on_signals
from train.baselines import BASELINES, evaluate_baseline
from train.drift import FOLLOWED_KEYS, config_drift, flat
from train.curves import CURVE_FIELDS, read_curve, set_aside_points_beyond, write_curve
from train.reference_tables import read_report
from train.shipped_weights import HANDOFF, committed_frames, committed_weights, export_weights, shipped_frames
from train.task_overrides import CampaignOverrides

#: training order of the agents (the most informative first; ``constrained`` needs ``scheduled``'s energy)
ORDER = ("audiopointgoal", "scheduled", "sparse_t5", "audiopointgoal_blind", "sparse_t2", "pointgoal", "constrained")
#: the protocol, the same for every agent: 16 envs on any machine (so frames per iteration do not
#: depend on the core count), 150-step rollouts, save every 25 iterations (60k frames), and the CNN
#: encoders in bf16 where this machine times them faster (``auto``, mjav.rl.precision: the weights stay
#: fp32, so a run continues on a machine without AMX in fp32); and three changes from the reference
#: paper's PPO for every agent, with their evidence in docs/campaign.md: 4 recurrent mini-batches (4x the
#: gradient steps per frame at the same compute), the polar GPS encoding with the log distance
#: (distance, ln(distance + 1 cm), cos, sin: val success 0.42 at 751k frames where (distance, cos, sin)
#: had 0.34) and the entropy coefficient 0.02 instead of 0.2 (with 0.2 the audio-visual agent never
#: succeeded in 662k frames; with 0.02 its val success was 0.20 at 252k)
PROTOCOL = ["env.num_envs=16", "runner.save_interval=25", "runner.log_interval=10",
            "runner.actor.encoder_precision=auto",
            "runner.algorithm.num_mini_batches=4", "runner.actor.pointgoal_encoding=polar_log",
            "runner.algorithm.entropy_coef=0.02"]
#: exit code when an env worker died (killed, out of memory): restartable, unlike a config error (1)
EXIT_WORKER_DIED = EnvWorkerError.exit_code
#: what the one-line exit message of a stopped campaign says to do (a signal or a dead env worker)
GO_ON = "nothing finished is lost (training saved its last finished iteration); continue with the same command"
DEFAULT_RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results" / "reference"


class Campaign:
    """The campaign's state on disk and the steps that advance it (see the module docstring)."""

    def __init__(self, frames: int, runs_dir: Path, results_dir: Path, agents: tuple[str, ...] = ORDER,
                 milestones: tuple[int, ...] | None = None, curve_every: int = 250_000, curve_episodes: int = 100,
                 test_episodes: int = 1000, overrides: list[str] | None = None, log=None) -> None:
        self.frames = frames
        self.milestones = tuple(sorted(milestones or {frames // 2, frames}))
        self.runs_dir, self.results_dir = Path(runs_dir), Path(results_dir)
        self.agents, self.curve_every = agents, curve_every
        self.curve_episodes, self.test_episodes = curve_episodes, test_episodes
        self.overrides = list(overrides or [])
        self.log = log or _log
        # the scripted baselines run on their own agents' configs: a task option may be for them alone
        self._overrides = CampaignOverrides(self.overrides, agents, tuple(b.runs_on for b in BASELINES.values()),
                                            lambda a, given: build_config(a, "full", PROTOCOL + given))

    # ------------------------------------------------------------------ paths and state
    def run_dir(self, agent: str) -> Path:
        """The agent's run folder (checkpoints, tensorboard log, its own curve.csv)."""
        return self.runs_dir / agent

    def out_dir(self, agent: str) -> Path:
        """The agent's results folder (what ships)."""
        return self.results_dir / agent

    def config(self, agent: str) -> dict:
        """The agent's training config: its preset at the reference scale plus the protocol."""
        extra = []
        if agent == "constrained":
            extra.append(f"constraint.budget_joules={self.constrained_budget()}")
        # an override reaches the agents that take it (depth_size: not the blind agent; depth_penalty_ramp: the
        # scheduled agent, not the always-on agent the baselines run on)
        def build(given: list[str]) -> dict:
            return build_config(agent, "full", PROTOCOL + extra + given)

        return build(self._overrides.reaching(agent, build))

    def constrained_budget(self) -> float:
        """The scheduled agent's measured depth energy per test episode (joules), so the two compare."""
        report = read_report(self.out_dir("scheduled") / "eval_test.json")
        if report is None:
            raise ConfigError("the constrained agent's budget is the scheduled agent's depth energy: "
                              "train and evaluate 'scheduled' first")
        return round(float(report["mean"]["energy_depth"]), 3)

    def _newest(self, agent: str) -> tuple[Path | None, dict | None]:
        """The newest checkpoint of the agent's run that reads, and its contents (None, None without one)."""
        from mjav.rl.checkpoints import newest_readable

        if not self.run_dir(agent).is_dir():
            return None, None
        found, state, _ = newest_readable(self.run_dir(agent))
        return found, state

    def frames_done(self, agent: str, cfg: dict) -> int:
        """Frames of the newest checkpoint of the agent's run that reads (0 without one)."""
        _, state = self._newest(agent)
        return 0 if state is None else _frames(state, cfg)

    def evaluated_frames(self, agent: str) -> int:
        """Frames of the agent's shipped test evaluation (0 without one)."""
        report = read_report(self.out_dir(agent) / "eval_test.json")
        return int(report.get("frames", 0)) if report else 0

    # ------------------------------------------------------------------ steps
    def run(self) -> None:
        """Advance every agent through every milestone; write the tables after each milestone."""
        for milestone in self.milestones:
            for agent in self.agents:
                self.advance(agent, milestone)
                # as each agent lands, not after all seven (a milestone takes days): the scripted baselines once, after
                # the first agent's evaluation, and the tables and SPL figure with every agent evaluated so far
                self.baselines()
                self.write_tables()
        self.log(f"campaign: all {len(self.agents)} agents at {self.frames:,} frames")

    def advance(self, agent: str, target: int) -> None:
        """Train ``agent`` to ``target`` frames (curve points on the way), then evaluate and export it."""
        if self.evaluated_frames(agent) >= target:
            return
        cfg = self.config(agent)
        fpi = frames_per_iteration(cfg)
        run_dir = self.run_dir(agent)
        done = self.frames_done(agent, cfg)
        folder, init = committed_weights(self.out_dir(agent), newer_than=done)  # loaded only when ahead of the run
        if init is not None:  # a new machine, or one whose run folder fell behind
            self.check_drift(agent, cfg, folder)
            where = f"no run folder in {run_dir}" if done == 0 else f"{run_dir} is at {done:,} frames"
            done = int(init["frames"])
            what = ("evaluating them again (no eval_test.json at that milestone)" if done >= target
                    else "starting from them with a fresh optimizer")
            self.log(f"campaign: {agent}: {where}; the committed weights at {done:,} frames ({folder}): {what}")
        elif done > 0:
            self.check_drift(agent, cfg, run_dir)
        self.set_aside_lost_curve_points(agent, done)
        if init is None and done > 0 and (done >= target or done % self.curve_every < fpi):
            self.curve_point(agent, cfg, done)  # a run killed between training and its curve point
        while done < target:
            point = min(target, (done // self.curve_every + 1) * self.curve_every)
            cfg = resolve_budget({**cfg, "frames": point})
            self.log(f"campaign: {agent}: training {done:,} -> {cfg['runner']['max_iterations'] * fpi:,} frames")
            self._train(cfg, run_dir, init)
            init = None
            done = self.frames_done(agent, cfg)
            self.curve_point(agent, cfg, done)
            if done < target:  # the results folder holds the run at its newest point, should the machine go
                self._hand_off(agent)
        self.finish(agent, cfg, done)

    def check_drift(self, agent: str, cfg: dict, folder: Path) -> None:
        """Refuse to continue weights trained under other settings than the campaign's (budget aside).

        The constrained agent's energy budget (``FOLLOWED_KEYS``) is no drift: it follows the scheduled
        agent's newest test evaluation, so at each milestone the two compare at the same energy; a change
        is logged in one line and the run continues (the Lagrange multiplier adapts to the new budget).

        Training resumes with the campaign's config, so a protocol changed under a run (another encoding
        of the GPS, another mini-batch count) would silently continue its weights under the new one.
        """
        path = folder / "config.yaml"
        if not path.exists():
            return
        recorded = load_config(path)
        drift = config_drift(recorded, cfg)
        was, now = flat(recorded), flat(cfg)
        for key in FOLLOWED_KEYS:
            old, new = was.get(key), now.get(key)
            if old != new:
                self.log(f"campaign: {agent}: {key} {old} -> {new} (it follows the scheduled agent's newest test "
                         f"evaluation); the run continues, its multiplier adapting from where it was")
        if drift:
            more = f" (and {len(drift) - 1} more: {', '.join(d.split('=')[0] for d in drift[1:])})" if drift[1:] else ""
            raise ConfigError(f"{agent}: {path} was trained with {drift[0]}{more}; to continue it, run with "
                              f"the same settings (--set); to train {agent} again under these, move {folder} aside")

    def _train(self, cfg: dict, run_dir: Path, init: dict | None) -> None:
        from mjav.rl.training import train

        train(cfg, run_dir, resume=run_dir if init is None else None, initial_weights=init)

    def _checkpoint(self, agent: str) -> Path:
        found, _ = self._newest(agent)
        if found is None:
            raise ConfigError(f"{agent}: no checkpoint in {self.run_dir(agent)} after training")
        return found

    def _evaluate(self, agent: str, split: str, episodes: int, ckpt: Path | None = None) -> dict:
        """``ckpt`` (default: the run's newest checkpoint) on ``episodes`` fixed episodes of ``split``, 16 envs,
        seed 0: what ``mjav-eval CKPT --split SPLIT --episodes N`` runs with the config beside it."""
        from mjav.rl.evaluation import evaluate

        ckpt = ckpt or self._checkpoint(agent)
        cfg = load_config(ckpt.parent / "config.yaml")
        return evaluate(cfg, str(ckpt), episodes, split, num_envs=16, seed=0)

    def curve_point(self, agent: str, cfg: dict, frames: int) -> None:
        """One row of the learning curve: the policy at ``frames`` on the val episodes (once per point)."""
        path = self.run_dir(agent) / "curve.csv"
        # the union of the run's and the shipped curve: on a new machine the run folder starts empty
        rows = list({int(r["frames"]): r for r in read_curve(self.out_dir(agent) / "curve.csv") + read_curve(path)}
                    .values())
        if any(int(r["frames"]) == frames for r in rows):
            return
        t0 = time.perf_counter()
        report = self._evaluate(agent, "val", self.curve_episodes)
        m = report["mean"]
        row = {k: m.get(k, float("nan")) for k in CURVE_FIELDS}
        row.update(frames=frames, episodes=report["num_episodes"], seconds=round(time.perf_counter() - t0, 1))
        rows.append(row)
        write_curve(path, rows)
        self.out_dir(agent).mkdir(parents=True, exist_ok=True)
        write_curve(self.out_dir(agent) / "curve.csv", rows)
        self.log(f"campaign: {agent} at {frames:,} frames: val success {m['success']:.3f}, SPL {m['spl']:.3f}")

    def finish(self, agent: str, cfg: dict, frames: int) -> None:
        """Write the agent's results folder: its weights (fp16) and config, then the test evaluation of
        those shipped weights, so that ``mjav-eval docs/results/reference/<agent> --out F`` reproduces
        ``eval_test.json`` episode for episode (the fp32 checkpoint's sampled actions differ)."""
        out = self.out_dir(agent)
        out.mkdir(parents=True, exist_ok=True)
        ckpt, state = self._newest(agent)
        handoff = out / HANDOFF
        # the run's checkpoint only if it is these frames' (a run folder left behind by a handoff is not)
        if ckpt is not None and _frames(state, cfg) == frames:
            _ship(ckpt, out, frames)
        elif shipped_frames(handoff) == frames:  # no run folder, a run handed off after its training ended
            for name in ("policy.pt", "critic.pt", "config.yaml"):
                atomic_write_bytes(out / name, (handoff / name).read_bytes())
        elif shipped_frames(out) != frames:  # no run folder: only the committed weights of these frames
            raise ConfigError(f"{agent}: no checkpoint of {frames:,} frames in {self.run_dir(agent)} and no "
                              f"committed policy.pt of {frames:,} frames in {out}")
        handed = shipped_frames(handoff)
        if handed is not None and handed <= frames:  # the milestone's weights supersede the handoff
            shutil.rmtree(handoff)
            self.log(f"campaign: {agent}: removed {handoff} (the weights at {frames:,} frames supersede it)")
        report = self._evaluate(agent, "test", self.test_episodes, out / "policy.pt")
        report["frames"] = frames
        report["agent"] = agent
        if (cfg.get("constraint") or {}).get("budget_joules") is not None:  # where the budget came from
            report["budget_joules"] = {"joules": cfg["constraint"]["budget_joules"],
                                       "from": f"scheduled/eval_test.json at {self.evaluated_frames('scheduled'):,} frames"}
        report["checkpoint"] = "policy.pt"
        with atomic_file(out / "eval_test.json") as tmp:
            Path(tmp).write_text(json.dumps(report, indent=1) + "\n")
        m = report["mean"]
        self.log(f"campaign: {agent} at {frames:,} frames: test success {m['success']:.3f}, SPL {m['spl']:.3f} "
                 f"({report['num_episodes']} episodes) -> {out}")

    def handoff(self) -> list[str]:
        """Write the weights of every run in progress (ahead of its committed weights, short of its next
        evaluation) into ``<agent>/handoff/`` (actor and critic in fp16, and the config), so that a machine
        without the run folders continues it from there; returns the agents handed off.

        A milestone is hours of training away and a machine may not come back: without this, a run that
        spans machines starts again from its last milestone (on 2026-12-17 a new machine lost sparse_t5's
        900,000 frames, 1 h 32 min of training). The milestone's export removes the handoff again. Training
        also hands each run off after every curve point short of its milestone, so a machine that goes
        without a ``--handoff`` leaves its run's last curve point in the results folder (on 2026-12-22 one
        lost sparse_t2's ~500,000 frames so).
        """
        return [agent for agent in self.agents if self._hand_off(agent)]

    def _hand_off(self, agent: str) -> bool:
        """``agent``'s newest checkpoint into ``<agent>/handoff/`` if it is ahead of the committed weights."""
        ckpt, state = self._newest(agent)
        if ckpt is None:
            return False
        frames = _frames(state, load_config(ckpt.parent / "config.yaml"))
        out = self.out_dir(agent)
        if frames <= max(committed_frames(out) or 0, self.evaluated_frames(agent)):
            return False
        _ship(ckpt, out / HANDOFF, frames)
        self.log(f"campaign: {agent}: handed off {frames:,} frames to {out / HANDOFF} (commit it; a machine "
                 f"without {self.run_dir(agent)} continues from it)")
        return True

    def set_aside_lost_curve_points(self, agent: str, frames: int) -> None:
        """The agent's curve points beyond ``frames``, where training starts from, measured weights that are
        gone: they move to ``curve_lost.csv`` and the run's own points replace them (one line says which)."""
        aside = self.out_dir(agent) / "curve_lost.csv"
        lost = set_aside_points_beyond(frames, (self.out_dir(agent) / "curve.csv", self.run_dir(agent) / "curve.csv"),
                                       aside)
        if lost:
            self.log(f"campaign: {agent}: the curve points at {', '.join(f'{f:,}' for f in lost)} frames measured "
                     f"weights that are gone (training starts at {frames:,}): moved to {aside}")

    def baselines(self) -> None:
        """The scripted baselines (``train.baselines.BASELINES``) on the test episodes (once per episode count)."""
        out = self.results_dir / "baselines"
        out.mkdir(parents=True, exist_ok=True)
        for name, baseline in BASELINES.items():
            path = out / f"{name}.json"
            done = read_report(path)
            if done is not None and done.get("num_episodes") == self.test_episodes:
                continue  # another --test-episodes redoes them, so the baselines stand on the agents' episodes
            report = evaluate_baseline(name, self.config(baseline.runs_on), self.test_episodes)
            with atomic_file(path) as tmp:
                Path(tmp).write_text(json.dumps(report, indent=1) + "\n")
            self.log(f"campaign: baseline {name}: test success {report['mean']['success']:.3f}")

    def write_tables(self) -> None:
        """``README.md`` of the results folder: Tables 1 and 2 beside the reference paper's numbers."""
        from train.reference_tables import reference_readme

        # every agent with a report, not only this run's --agents: a campaign continued for one agent
        # would otherwise rewrite the README with the other six as "not trained yet"
        text = reference_readme(self.results_dir, ORDER)
        with atomic_file(self.results_dir / "README.md") as tmp:
            Path(tmp).write_text(text)

    def status(self) -> str:
        """One line per agent: frames trained, frames evaluated, curve points."""
        lines = [f"campaign to {self.frames:,} frames (milestones {', '.join(f'{m:,}' for m in self.milestones)}); "
                 f"runs in {self.runs_dir}, results in {self.results_dir}"]
        for agent in self.agents:
            try:
                done = self.frames_done(agent, self.config(agent))
                trained = f"{done:,}"
            except ConfigError as exc:
                done, trained = None, f"waiting ({exc})"
            committed = committed_frames(self.out_dir(agent)) if done is not None else None
            if committed is not None and committed > done:  # a new machine (or a run folder left behind)
                trained = f"{done:,} (continues from the committed weights at {committed:,})"
            curve = len(read_curve(self.out_dir(agent) / "curve.csv"))
            lines.append(f"  {agent:22s} trained {trained:>12s}   evaluated {self.evaluated_frames(agent):>10,}   "
                         f"curve points {curve}")
        return "\n".join(lines)


def _frames(state: dict, cfg: dict) -> int:
    """Frames trained by a checkpoint's contents ``state`` of a run under ``cfg``."""
    return (int(state["iter"]) + 1) * frames_per_iteration(cfg)


def _ship(checkpoint: Path, folder: Path, frames: int) -> None:
    """The checkpoint's fp16 actor and critic and its run's config into ``folder`` (a milestone or a handoff)."""
    export_weights(checkpoint, folder, frames)
    atomic_write_bytes(folder / "config.yaml", (checkpoint.parent / "config.yaml").read_bytes())


def _log(line: str) -> None:
    print(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {line}", flush=True)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m train.campaign", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--frames", default="4M", help="frames per agent (default 4M, the reference paper's)")
    p.add_argument("--milestones", nargs="*", help="frame counts at which every agent is evaluated and shipped "
                                                   "(default: half the budget and the budget)")
    p.add_argument("--agents", nargs="*", choices=ORDER, help="only these agents (default all seven, in order)")
    p.add_argument("--runs-dir", help="where the run folders live (default <user cache>/campaign)")
    p.add_argument("--results-dir", default=str(DEFAULT_RESULTS), help="results folder (default docs/results/reference)")
    p.add_argument("--curve-every", default="250k", help="frames between learning-curve points (default 250k)")
    p.add_argument("--curve-episodes", type=int, default=100, help="val episodes per curve point (default 100)")
    p.add_argument("--test-episodes", type=int, default=1000, help="test episodes per evaluation (default 1000)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override for every agent (write down why: it must be the same for all)")
    p.add_argument("--status", action="store_true", help="print where the campaign stands and exit")
    p.add_argument("--handoff", action="store_true",
                   help="write the weights of the runs in progress into <agent>/handoff/ of the results folder and "
                        "exit: commit them, and a machine without the run folders continues from there")
    return p


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        campaign = Campaign(
            parse_frames(args.frames), Path(args.runs_dir) if args.runs_dir else cache_dir("campaign"),
            Path(args.results_dir), tuple(args.agents or ORDER),
            tuple(parse_frames(m) for m in args.milestones) if args.milestones else None,
            parse_frames(args.curve_every), args.curve_episodes, args.test_episodes, args.overrides)
        print(campaign.status(), flush=True)
        if args.handoff:
            handed = campaign.handoff()
            print(f"train.campaign: handed off {', '.join(handed) or 'nothing (no run ahead of its committed weights)'}")
        elif not args.status:
            with stop_on_signals():
                campaign.run()
    except ConfigError as exc:
        raise SystemExit(f"train.campaign: {exc}") from None
    except TrainingInterrupted as exc:
        print(f"train.campaign: stopped by {exc}; {GO_ON}", file=sys.stderr, flush=True)
        return 128 + exc.signum
    except EnvWorkerError as exc:  # e.g. a worker killed by the OOM killer: the next start continues
        print(f"train.campaign: {str(exc).splitlines()[0]}; {GO_ON} (exit code {EXIT_WORKER_DIED}: restartable)",
              file=sys.stderr, flush=True)
        return EXIT_WORKER_DIED
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
