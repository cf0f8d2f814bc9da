"""Training: typed config, resumable loop, safetensors checkpoints, DDP via torchrun."""

from prgflow.training.config import TrainConfig, config_from_dict, load_config
from prgflow.training.loop import train

__all__ = ["TrainConfig", "config_from_dict", "load_config", "train"]
