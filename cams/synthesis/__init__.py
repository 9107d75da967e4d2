"""The synthesizer: from an object, its goals and a start hand to a hand motion.

- :func:`synthesize`: the planner's samples matched onto the object, then the two fits (or a
  baseline of :mod:`cams.baselines`); :func:`synthesize_methods` several methods at once;
- :class:`StartHand`, :func:`load_start_hand`, :func:`default_start_hand`: H0;
- :class:`SynthesisSettings`: the fits' steps and weights;
- :mod:`cams.synthesis.plan`: the planner's samples on the real surface, per frame;
- :mod:`cams.synthesis.optimize`: stage 1 (finger embeddings) and stage 2 (contact and
  penetration), on :mod:`cams.fitting`.
"""

from cams.synthesis.optimize import SynthesisSettings
from cams.synthesis.plan import Plan, sample_plans
from cams.synthesis.start import StartHand, default_start_hand, load_start_hand
from cams.synthesis.synthesize import METHODS, Synthesis, synthesize, synthesize_methods

__all__ = [
    "METHODS",
    "Plan",
    "StartHand",
    "Synthesis",
    "SynthesisSettings",
    "default_start_hand",
    "load_start_hand",
    "sample_plans",
    "synthesize",
    "synthesize_methods",
]
