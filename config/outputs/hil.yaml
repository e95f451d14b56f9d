# Thrusters in the SITL through HIL_ACTUATOR_CONTROLS (the default of `rov-sitl`).
type: hil
