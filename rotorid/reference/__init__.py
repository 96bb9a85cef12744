"""Independent-engine reference models (Exudyn); nothing here imports the user model.

* :func:`simulate_reference` - the rotor with geometrically exact beam blades
  (:mod:`rotorid.reference.exudyn_model`), the source of the "measurements";
* :func:`simulate_segment_reference` - the user model's finite-segment topology rebuilt
  in Exudyn (:mod:`rotorid.reference.segment_model`), a cross-engine check;
* :func:`sample_sensors` - true and noisy virtual sensor signals
  (:mod:`rotorid.reference.sensors`).

Exudyn is imported only when a model is built.
"""

from rotorid.reference.exudyn_model import (
    ReferenceResult,
    simulate_reference,
    solve_static_reference,
)
from rotorid.reference.segment_model import SegmentResult, simulate_segment_reference
from rotorid.reference.sensors import sample_sensors

__all__ = [
    "ReferenceResult",
    "SegmentResult",
    "sample_sensors",
    "simulate_reference",
    "simulate_segment_reference",
    "solve_static_reference",
]
