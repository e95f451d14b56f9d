# An ESC lost (issue 13): the realistic helix over DroneCAN thrusters (the two-process SITL
# with `--thrusters can`: the autopilot sees the ESC fall silent and re-allocates over the five
# left), each of the vectored6 frame's thrusters in turn dying at 20 s, 2 seeds: 12 runs.
name: esc_loss
scenario: helix_esc_loss
runner: sitl
thrusters: can
seeds: 2
tolerance: {metric: rmse_after_5s_m, max: 0.05}
grid:
  thruster_faults:
    - [{thruster: 0, at_s: 20.0, kind: silent}]
    - [{thruster: 1, at_s: 20.0, kind: silent}]
    - [{thruster: 2, at_s: 20.0, kind: silent}]
    - [{thruster: 3, at_s: 20.0, kind: silent}]
    - [{thruster: 4, at_s: 20.0, kind: silent}]
    - [{thruster: 5, at_s: 20.0, kind: silent}]
