"""The TAMP formalism (Hadfield-Menell et al. 2016): fluents, schemas, problems."""

from tamprl.core.predicate import ConstraintBlock, Predicate, Violation
from tamprl.core.problem import Problem
from tamprl.core.schema import ActionSchema, Condition
from tamprl.core.types import Param, ParamType

__all__ = ["ActionSchema", "Condition", "ConstraintBlock", "Param", "ParamType", "Predicate", "Problem", "Violation"]
