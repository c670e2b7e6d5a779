"""The laser firmware's tables for tests: the laser design's calibration and integer path."""

from __future__ import annotations

from firmware_model.calibration import Calibration, build_calibration, design_info
from firmware_model.design import design
from firmware_model.discretise import ActuatorSpec, DiscreteController, Discretisation, realise
from firmware_model.laser_fixed import LaserFixed, laser_fixed
from firmware_model.laser_float import LaserController, realise_laser
from firmware_model.tuning import LaserTuning
from plant_sim.laser import LaserSpec
from plant_sim.sensors import SensorSuite


def laser_tables(tuning: LaserTuning | None = None, laser: LaserSpec | None = None
                 ) -> tuple[DiscreteController, Calibration, LaserController, LaserFixed]:
    """The two-sensor realisation and calibration of the laser design (raised reference),
    its float laser path and the integer one."""
    tuning, laser = tuning or LaserTuning(), laser or LaserSpec()
    d = design()
    dc = realise(d, sensors=SensorSuite(), actuator=ActuatorSpec(),
                 ref_raise_m=tuning.ref_raise_m)
    cal = build_calibration(dc, sensors=SensorSuite(), actuator=ActuatorSpec(),
                            design_info=design_info(d, method=Discretisation.ZOH))
    lc = realise_laser(d, phi=dc.phi, laser=laser, ts=dc.ts, tuning=tuning)
    return dc, cal, lc, laser_fixed(lc, cal)
