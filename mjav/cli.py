"""Console entry points ``mjav-train``, ``mjav-eval`` (thin: the work is in ``mjav.rl.cli``) and ``mjav-bake``.

Imports are deferred so that ``--help`` is fast and environment worker processes, which re-run the
main module, do not pay for torch and rsl-rl twice.
"""
from __future__ import annotations


def train_main(argv: list[str] | None = None) -> int:
    """``mjav-train``: PPO training of a preset agent (see ``mjav.rl.cli``)."""
    from mjav.rl.cli import train_main as main

    return main(argv)


def eval_main(argv: list[str] | None = None) -> int:
    """``mjav-eval``: evaluate a checkpoint on the test split's fixed episodes (see ``mjav.rl.cli``)."""
    from mjav.rl.cli import eval_main as main

    return main(argv)


def bake_main(argv: list[str] | None = None) -> None:
    """``mjav-bake --scene NAME [--spacing 0.5] [--workers 2]``: bake ahead of training.

    The scenes are the domain's (``--domain``, a scene source of ``mjav.scenes.sources``): ``--scene``
    names them, else ``--split`` lists them; each is baked at the points the audio sensor bakes it at
    (``mjav.acoustics.points.scene_acoustics`` of its scene bundle), so training reads the same cache folder.
    """
    import argparse
    import logging
    import time
    from pathlib import Path

    ap = argparse.ArgumentParser(description="Bake scene acoustics (direct, image sources, late tail) into the cache.")
    ap.add_argument("--domain", default="apartment", help="scene source (default apartment: the catalog)")
    ap.add_argument("--scene", nargs="+", help="catalog scene name(s) or scene folder(s)")
    ap.add_argument("--split", choices=("train", "val", "test"), help="without --scene: every scene of this split")
    ap.add_argument("--path", help="the mesh file of the 'scan' domain")
    ap.add_argument("--spacing", type=float, default=0.5, help="receiver lattice spacing in metres")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--spectrograms", action="store_true",
                    help="also bake the scene's spectrogram table (every observation; see mjav.sensors.spectrogram_table)")
    ap.add_argument("--sound", nargs="+", default=["telephone"], help="sounds of the tables (default telephone)")
    ap.add_argument("--heading-bin", type=float, default=2.0,
                    help="heading bin of the tables in degrees, as the task's heading_bin_deg (default 2; 10 is 5x smaller)")
    ap.add_argument("--head", default="spherical", help="head model of the tables: spherical, kemar or none")
    ap.add_argument("--audio-seed", type=int, default=0, help="tail-noise seed of the tables (task audio_seed)")
    args = ap.parse_args(argv)
    if args.scene is None and args.split is None and args.path is None:
        ap.error("name the scenes: --scene NAME [NAME ...], or --split train|val|test, or --domain scan --path MESH")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from mjav.scenes.sources import SceneSourceError, scene_refs

    try:
        refs = scene_refs(args.domain, {"scene": args.scene, "split": args.split or "train", "path": args.path})
    except SceneSourceError as e:
        ap.error(str(e))  # one line, exit status 2
    from mjav.suite.physics import scene_bundle

    if args.spectrograms:
        from mjav.sensors.spectrogram import AudioOptions, prepare_bundles

        for ref in refs:
            bundle = scene_bundle(ref)  # the task's default grid and 48 goal candidates, as the sensor's bundle
            for sound in args.sound:
                t0 = time.perf_counter()
                options = AudioOptions(receiver_spacing=args.spacing, sound=sound, head=args.head,
                                       heading_bin_deg=args.heading_bin, audio_seed=args.audio_seed,
                                       spectrogram_table="bake")  # built and verified in full (rebuilt if corrupt)
                (tab,) = prepare_bundles(options, [bundle], num_workers=args.workers)
                print(f"{getattr(ref, 'name', ref)} / {sound}: spectrogram table {tab.data.shape} in "
                      f"{time.perf_counter() - t0:.1f} s, {tab.path.stat().st_size / 1e9:.2f} GB at {tab.path}")
        return
    from mjav.acoustics.points import scene_acoustics

    for ref in refs:
        bundle = scene_bundle(ref)  # the task's default grid and 48 goal candidates, as the sensor's bundle
        t0 = time.perf_counter()
        result = scene_acoustics(bundle, args.spacing, num_workers=args.workers)
        size = sum(f.stat().st_size for f in Path(result.path).glob("*.npz")) / 2**20
        print(f"{bundle.scene.name}: {result.num_sources} sources x {result.num_receivers} receivers, "
              f"{time.perf_counter() - t0:.1f} s, {size:.1f} MiB at {result.path}")
