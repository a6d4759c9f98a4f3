"""The firmware on the chip: the scheduler, the estimator, the controller and its ESC driver, the flight
modes, missions and fence, the parameters and the vehicle's MAVLink link."""
