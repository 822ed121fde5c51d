"""Planners to compare against (paper sec. V-B and VI-A), on the planner's scenes and objectives.

- `fixed_grasp`: the grasps frozen at the block centres, keyframes and motion optimised (Fig. 5).
- `sequential`: grasp, then IK, then motion, each solved once without feedback.
- `penalty_method`: the lower levels' optimality conditions as a squared penalty, all variables at once.
"""

from .fixed_grasp import fixed_grasp as fixed_grasp
from .penalty import penalty_method as penalty_method
from .penalty import penalty_terms as penalty_terms
from .sequential import sequential as sequential
