"""Calibration: learn the car from its own drives.

* :func:`calibrate` -- a start gain file and drives in, the calibrated gain file out
  (reference with surveyed profiles, or blind from accelerations and speed), for the
  tyre-force recovery and for the observer;
* :class:`Drive` -- one drive's data; :class:`CalibrationError` -- the refusals (too short,
  too smooth, one sensor where two are needed, no speed);
* the estimators on arrays: :func:`fit_tyre_ratios` and :func:`fit_suspension_ratios`
  (blind), :func:`reference_tyre_ratios` and :func:`identify_car` (reference: output
  error against surveyed profiles; :func:`reference_observer_ratios` is the older
  optimiser search of the observer's car with fixed gains);
* :func:`retune_gains` -- the observer's gains re-tuned for a calibrated car;
  :func:`retune_switched_kalman` -- the switched fixed-lag smoother (the damper's
  asymmetry carried) tuned for it; :func:`validation_error` -- a gain file's runtime error
  on the surveyed drives;
* many drives: :class:`SpectralAccumulator` (hours of drives streamed into spectra per
  speed bin, bounded memory, mergeable), :func:`fit_fleet` and :func:`calibrate_fleet`
  (the ratios and the gain file from it).

The command line is ``python -m road_env.calibrate``.
"""

from road_env.calibration.blind import (
           SpectralFit,
           SuspensionFit,
           fit_suspension_ratios,
           fit_tyre_ratios,
)
from road_env.calibration.calibrate import Calibration, UnreliableCalibration, calibrate
from road_env.calibration.drives import CalibrationError, Drive
from road_env.calibration.fleet import (
           FleetFit,
           SpectralAccumulator,
           calibrate_fleet,
           fit_fleet,
)
from road_env.calibration.identify import CarIdentification, identify_car
from road_env.calibration.reference import (
           CarRatioBounds,
           ObserverReferenceFit,
           ReferenceFit,
           car_from_ratios,
           car_ratios,
           reference_observer_ratios,
           reference_tyre_ratios,
)
from road_env.calibration.retune import (
           GainRetune,
           KalmanRetune,
           retune_gains,
           retune_switched_kalman,
           validation_error,
)

__all__ = [
           "Calibration",
           "CalibrationError",
           "CarIdentification",
           "CarRatioBounds",
           "Drive",
           "FleetFit",
           "GainRetune",
           "KalmanRetune",
           "ObserverReferenceFit",
           "ReferenceFit",
           "SpectralAccumulator",
           "SpectralFit",
           "SuspensionFit",
           "UnreliableCalibration",
           "calibrate",
           "calibrate_fleet",
           "car_from_ratios",
           "car_ratios",
           "fit_fleet",
           "fit_suspension_ratios",
           "fit_tyre_ratios",
           "identify_car",
           "reference_observer_ratios",
           "reference_tyre_ratios",
           "retune_gains",
           "retune_switched_kalman",
           "validation_error",
]
