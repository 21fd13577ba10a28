"""intervalws: certified workspace and joint-space maps of parallel robots.

Every statement about a box is proven with interval arithmetic (outward rounding, Krawczyk
certificates); what could not be decided at the requested resolution is reported as
undecided. See the README for the command line and docs/design.md for the design notes.

>>> import intervalws as iw
>>> model = iw.load_model("orthoglide")
>>> model.det_B.factor()
-8*(-rho1 + x)*(-rho2 + y)*(-rho3 + z)
"""

from .errors import InputError, ModelError
from .model import Model, load_model, list_models
from .paving import Paving, INSIDE, OUTSIDE, UNDECIDED, PENDING
from .maps import map_workspace, map_joint_space, resume
from .connectivity import components
from .aspects import aspects, sheet_graph
from .uniqueness import basic_regions, uniqueness_domains
from .trajectory import check_trajectory, TrajectoryResult
from .assembly import find_assembly_mode_path, certify_assembly_mode_path, AssemblyPath
from .report import report
from .setinv import pave_set, SetPaving
from .cusps import cusps, cusp_system, CuspResult, CuspCurves
from .cusp_whitney import certify_cusps
from .characteristic import characteristic_surfaces, CharacteristicSets
from .accuracy import accuracy, AccuracyResult, AccuracyMap, condition_map, ConditionMap
from .export import export
from .points import solve_dkp, solve_ikp, PointSolutions
from .design import design_map

__version__ = "0.1.0"

__all__ = [
    "ModelError", "InputError", "Model", "load_model", "list_models", "Paving", "INSIDE", "OUTSIDE",
    "UNDECIDED", "PENDING", "map_workspace", "map_joint_space", "resume", "components",
    "aspects", "basic_regions", "uniqueness_domains", "sheet_graph", "check_trajectory",
    "TrajectoryResult", "find_assembly_mode_path", "certify_assembly_mode_path", "AssemblyPath", "report", "pave_set", "SetPaving", "export",
    "solve_dkp", "solve_ikp", "PointSolutions",
    "accuracy", "AccuracyResult", "AccuracyMap", "condition_map", "ConditionMap",
    "cusps", "cusp_system", "CuspResult", "CuspCurves", "characteristic_surfaces",
    "CharacteristicSets", "certify_cusps",
    "design_map",
    "__version__",
]
