"""The built-in demonstration dataset: grasp modes as data, the per-sequence generator,
storage (motion files and a manifest, resumable), human-likeness measurements.

- :mod:`cams.dataset.grasp_modes`: the mode files (cams/data/grasp_modes/), their loader and
  the matching of a mode's contact templates onto an instance;
- :mod:`cams.dataset.sequence`: one sequence, a pure function of (category, instance, mode,
  seed, hand), solved with :mod:`cams.fitting`;
- :mod:`cams.dataset.storage`: the plan (split by instance, modes balanced), the folder, the
  manifest, ``resume``;
- :mod:`cams.dataset.quality`: joint limits, pad angles, self-penetration, accelerations,
  moving without contact;
- filmstrips of a sequence: :mod:`cams.viz.filmstrip`.

Importing this package imports nothing heavy; each module imports torch and the engine when
its functions run.
"""
