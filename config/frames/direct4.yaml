# Ideal actuation for the paper benchmark over two processes: one linear, lag-free "thruster"
# per degree of freedom (the paper applies tau directly: no thruster model, no saturation;
# the limits are only the scale of the normalised command, far beyond any demand).
name: direct4
thruster_model:
  max_forward_n: 100000.0
  max_reverse_n: 100000.0
  deadband: 0.0
  exponent: 1.0
  time_constant_s: 0.0
thrusters:
  - {name: surge, position_m: [0.0, 0.0, 0.0], direction: [1.0, 0.0, 0.0]}
  - {name: sway, position_m: [0.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0]}
  - {name: heave, position_m: [0.0, 0.0, 0.0], direction: [0.0, 0.0, 1.0]}
  # yaw: 1 N m per N through a 1 m lever (it also pushes sway; B stays invertible, so the
  # allocation is exact and the sway "thruster" cancels it)
  - {name: yaw, position_m: [1.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0]}
