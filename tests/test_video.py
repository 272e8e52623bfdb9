"""Episode records and videos: frame counts and sizes read back from the files, the depth-off panel, the CLI."""
import imageio.v2 as imageio
import numpy as np
import pytest

from mjav import suite
from mjav.policies import ForwardPolicy, RandomPolicy
from mjav.video import DEPTH_OFF_COLOR, DEPTH_ON_COLOR, _FrameRenderer, main, path_colors, record_episode, write_video


def _env(scene, task="pointgoal", steps=6, **kw):
    return suite.load("apartment", task, {"scene": scene, "seed": 0, "max_steps": steps, "depth_size": 32, **kw})


def _frames(path):
    with imageio.get_reader(path) as reader:
        return [np.asarray(f) for f in reader]


def test_record_holds_one_row_per_observation(open_room):
    env = _env(open_room)
    record = record_episode(env, RandomPolicy(seed=0))  # never stops: runs to the 6-step limit
    assert record.num_steps == 6 and record.metrics["num_steps"] == 6
    assert record.poses.shape == (7, 3) and record.geodesic.shape == (7,) and record.depth.shape == (7, 32, 32)
    assert record.collisions.shape == (6,) and record.rewards.shape == (6,)
    assert record.depth_on.all() and record.spectrogram is None and record.loudness is None
    assert np.all(np.diff(record.energy) > 0)  # every observation costs joules
    assert record.geodesic[0] == pytest.approx(env.episode.geodesic_distance, abs=1e-6)
    assert record.depth.max() > 0.5  # real depth, not blank frames


def test_mp4_and_gif_have_one_frame_per_observation(open_room, tmp_path):
    env = _env(open_room)
    record = record_episode(env, RandomPolicy(seed=1))
    mp4 = write_video(record, env.physics.bundle, tmp_path / "ep.mp4", fps=5, dpi=60)
    gif = write_video(record, env.physics.bundle, tmp_path / "ep.gif", fps=5)  # default 50 dpi
    for path, size in ((mp4, (432, 768)), (gif, (360, 640))):  # 12.8 x 7.2 in
        frames = _frames(path)
        assert len(frames) == record.num_steps + 1
        assert frames[0].shape[:2] == size
        assert not np.array_equal(frames[0], frames[-1])  # the robot moved


def test_depth_off_is_a_grey_panel_and_colours_the_path(open_room):
    env = _env(open_room, task="pointgoal_sparse", steps=4, depth_period=3)
    record = record_episode(env, ForwardPolicy())
    assert record.depth_on.tolist() == [True, False, False, True, False]
    assert np.all(record.depth[1] == 0)  # gated off: the blank observation
    assert path_colors(record) == [DEPTH_ON_COLOR, DEPTH_OFF_COLOR, DEPTH_OFF_COLOR, DEPTH_ON_COLOR]
    renderer = _FrameRenderer(record, env.physics.bundle, dpi=50)

    def panel(i):
        img = renderer.frame(i)
        box = renderer.depth_im.axes.get_window_extent()  # after a draw: the aspect-corrected box
        h = img.shape[0]  # window extents count from the bottom
        return img[int(h - box.y1) + 2:int(h - box.y0) - 2, int(box.x0) + 2:int(box.x1) - 2].astype(int)

    on, off = panel(0), panel(1)
    assert on.std() > 10  # a depth image
    grey = np.all(np.abs(off - 140) <= 3, axis=-1)  # matplotlib's "0.55" grey
    assert grey.mean() > 0.8  # all of it but the "depth off" label
    assert (np.all(np.abs(on - 140) <= 3, axis=-1)).mean() < 0.05


def test_cli_writes_a_gif_and_reports_bad_input(open_room, tmp_path, capsys):
    folder = open_room.save(tmp_path / "open_room")
    out = tmp_path / "cli.mp4"
    rc = main(["--task", "pointgoal", "--scene", str(folder), "--policy", "forward", "--out", str(out), "--gif",
               "--max-steps", "3"])
    assert rc == 0
    assert len(_frames(out.with_suffix(".gif"))) == 4
    assert main(["--task", "pointgoal", "--scene", str(folder), "--policy", "teleport", "--out", str(out)]) == 2
    assert "teleport" in capsys.readouterr().err
    assert main(["--task", "pointgoal", "--scene", "no_such_scene", "--out", str(out)]) == 2
    assert "no_such_scene" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--max-steps", "0"])


def test_action_names_agree_with_the_actions_that_end_an_episode():
    """The overlay's and the training log's names (mjav.suite.navigation.action_name) for the 8 actions of
    a depth-scheduling task: a request adds "+depth", and "stop" names exactly the actions that end it."""
    from mjav.suite.navigation import action_name, stop_actions

    names = [action_name(a) for a in range(8)]
    assert names == ["stop", "forward", "left", "right", "stop+depth", "forward+depth", "left+depth", "right+depth"]
    assert tuple(a for a, n in enumerate(names) if n.startswith("stop")) == stop_actions(8)
