"""A generic multilevel (N-level) optimisation solver with implicit sensitivities. Imports nothing robotic."""

from . import linalg as linalg
from .banded import BandedBlocks as BandedBlocks
from .banded import banded_cholesky as banded_cholesky
from .banded import banded_matvec as banded_matvec
from .banded import banded_solve as banded_solve
from .banded import banded_to_dense as banded_to_dense
from .flat import solve_flat as solve_flat
from .levels import Level as Level
from .levels import MultilevelProblem as MultilevelProblem
from .levels import Solution as Solution
from .newton import History as History
from .newton import NewtonOptions as NewtonOptions
from .newton import NewtonStats as NewtonStats
from .newton import Status as Status
from .strategies import BandedHessian as BandedHessian
from .strategies import BlockDiagonalHessian as BlockDiagonalHessian
from .strategies import DenseHessian as DenseHessian
