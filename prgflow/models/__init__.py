"""PRGFlow networks: blocks (one file per architecture), IC-STN stacking, zoo."""

from prgflow.models.budget import budget_params, count_flops, count_params, model_mb
from prgflow.models.stack import PRGFlowNet
from prgflow.models.warpconfig import canonical_warps, parse_warps
from prgflow.models.zoo import (
    ARCHS,
    REGISTERED,
    ModelSpec,
    create_model,
    create_model_from_spec,
    list_models,
    spec_from_name,
)

__all__ = [
    "ARCHS",
    "REGISTERED",
    "ModelSpec",
    "PRGFlowNet",
    "budget_params",
    "canonical_warps",
    "count_flops",
    "count_params",
    "create_model",
    "create_model_from_spec",
    "list_models",
    "model_mb",
    "parse_warps",
    "spec_from_name",
]
