"""State and unknown-input estimation: augmented Kalman filter, observability."""

from rotorid.estimation.akf import (
    Diagnostics,
    FilterResult,
    FilterState,
    check_covariance,
    combine_block_results,
    predict,
    run_block_filters,
    run_filter,
    update,
)
from rotorid.estimation.errors import FilterDiverged
from rotorid.estimation.model import (
    DiscreteModel,
    LinearModel,
    MeasureResult,
    StepResult,
    bdf1_spring_mass_damper,
    implicit_step_jacobians,
)
from rotorid.estimation.observability import (
    ObservabilityReport,
    augmented_jacobians,
    model_observability_report,
    observability_matrix,
    observability_report,
    position_sensor_rule,
)

__all__ = [
    "Diagnostics",
    "DiscreteModel",
    "FilterDiverged",
    "FilterResult",
    "FilterState",
    "LinearModel",
    "MeasureResult",
    "ObservabilityReport",
    "StepResult",
    "augmented_jacobians",
    "bdf1_spring_mass_damper",
    "check_covariance",
    "combine_block_results",
    "implicit_step_jacobians",
    "model_observability_report",
    "observability_matrix",
    "observability_report",
    "position_sensor_rule",
    "predict",
    "run_block_filters",
    "run_filter",
    "update",
]
