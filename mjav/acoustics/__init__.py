"""Geometric acoustics on scene meshes: exact direct and image-source paths, a ray-traced late tail,
octave-band materials, baking into a content-addressed cache, and binaural rendering.

Modules: ``materials`` (absorption/scattering table, air absorption), ``geometry`` (embree ray
engine), ``early`` (direct + image sources), ``tracer`` (stochastic late tail), ``response``
(:class:`~mjav.acoustics.response.AcousticBake`), ``bake`` (:func:`~mjav.acoustics.bake.bake`: one
cache file per source, baked ahead in parallel or on first use; the CLI is ``mjav-bake``), ``points``
(a scene's goal candidates and receiver lattice), ``render`` (binaural RIRs), ``rooms`` (validation
rooms; ``scripts/validate_acoustics.py`` gives the numbers of docs/acoustics.md). The sensor is
:class:`mjav.sensors.audio.BinauralAudio`.
"""
