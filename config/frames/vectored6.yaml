# Default frame (DESIGN 5): BlueROV2-style vectored layout fitted to the 0.44 x 0.33 x 0.30 m
# hull. Four horizontal thrusters at +-45 deg near the corners, two vertical. Body FRD: x
# forward, y right (starboard), z down; a positive command pushes the vehicle along `direction`.
# Max surge 4 x 0.707 x 51 = 144 N: holds roughly 1.5 m/s of current (drag 74 N at 1.5 m/s).
name: vectored6
thruster_model:              # T200-class at 16 V
  max_forward_n: 51.0
  max_reverse_n: 40.0
  deadband: 0.04             # of full command, around neutral
  exponent: 1.5              # thrust ~ (command beyond the deadband)^1.5
  time_constant_s: 0.1       # first-order lag of the thrust response
thrusters:
  - {name: front_right, position_m: [0.15, 0.11, 0.0], direction: [0.7071, -0.7071, 0.0]}
  - {name: front_left, position_m: [0.15, -0.11, 0.0], direction: [0.7071, 0.7071, 0.0]}
  - {name: rear_right, position_m: [-0.15, 0.11, 0.0], direction: [0.7071, 0.7071, 0.0]}
  - {name: rear_left, position_m: [-0.15, -0.11, 0.0], direction: [0.7071, -0.7071, 0.0]}
  - {name: vertical_right, position_m: [0.0, 0.11, 0.0], direction: [0.0, 0.0, 1.0]}
  - {name: vertical_left, position_m: [0.0, -0.11, 0.0], direction: [0.0, 0.0, 1.0]}
