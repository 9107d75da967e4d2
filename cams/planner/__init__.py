"""The CAMS-CVAE planner: the model (:mod:`cams.planner.model`), its training data
(:mod:`cams.planner.data`), loss, training loop, checkpoints and evaluation."""

from cams.planner.checkpoint import load_planner, pretrained_dir, read_card, save_planner
from cams.planner.data import TrainingData, load_training_data
from cams.planner.losses import LossWeights
from cams.planner.model import CamsCvae, PlannerConfig, PlannerOutput, planner_widths
from cams.planner.train import TrainSettings, train_planner

__all__ = [
    "CamsCvae",
    "LossWeights",
    "PlannerConfig",
    "PlannerOutput",
    "TrainSettings",
    "TrainingData",
    "load_planner",
    "load_training_data",
    "planner_widths",
    "pretrained_dir",
    "read_card",
    "save_planner",
    "train_planner",
]
