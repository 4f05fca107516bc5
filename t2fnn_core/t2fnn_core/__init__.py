"""t2fnn_core: interval type-2 fuzzy neural networks for inverse control (pure numpy, no ROS).

Units as in the paper: degrees in, millimetres out.
"""

from .fuzzy_sets import InputSets
from .model_file import ModelFileError, load_model
from .network import IT2FNN, T1FNN, RuleGrid
from .presets import paper_model, paper_rules
from .training import IlseResult, solve_batch_ls, train_ilse

__all__ = [
    "IT2FNN",
    "T1FNN",
    "IlseResult",
    "InputSets",
    "ModelFileError",
    "RuleGrid",
    "load_model",
    "paper_model",
    "paper_rules",
    "solve_batch_ls",
    "train_ilse",
]
