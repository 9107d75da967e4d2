"""The paper's baselines, adapted as the CAMS paper did, trained on the planner's training file:

- :mod:`cams.baselines.grasptta`: GraspTTA-style static grasps at the stage transitions
  (a CVAE), test-time adaptation, the motion interpolated between them;
- :mod:`cams.baselines.manipnet`: ManipNet-style fingers, frame by frame from geometric
  sensors, along CAMS's wrist trajectory;
- :mod:`cams.baselines.run`: their motions for :func:`cams.synthesis.synthesize` (and the
  "w/ opt" variants: then the synthesizer's stage 2 with the penetration term only);
- :mod:`cams.baselines.train`: the shared training loop and checkpoints (``<category>-<method>``
  with a JSON card).
"""

from cams.baselines.train import BaselineSettings, load_baseline, pretrained_baselines

__all__ = ["BASELINE_TRAINERS", "BaselineSettings", "load_baseline", "pretrained_baselines"]


def __getattr__(name: str) -> object:
    if name == "BASELINE_TRAINERS":
        from cams.baselines.grasptta import train_grasptta
        from cams.baselines.manipnet import train_manipnet

        return {"grasptta": train_grasptta, "manipnet": train_manipnet}
    raise AttributeError(name)
