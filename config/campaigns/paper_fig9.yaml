# The paper's case 2 (Figure 9) as a campaign: the comb of config/scenarios/paper_comb.yaml on
# the closed loop of benchmarks/closed_loop.py (perfect measurements, unlimited thrust, 1 kHz),
# the current step at 30 s swept 0 to 5 m/s, SMC / DSMC / OSMC / PID: 44 runs whose rmse_m are
# the numbers `python -m benchmarks.paper --json` prints in case2.rmse_m.
name: paper_fig9
scenario: paper_comb
runner: closed_loop
tolerance: {metric: rmse_m, max: 0.05}
grid:
  controller: [SMC, DSMC, OSMC, PID]
  current.steps.0.speed_mps: {from: 0.0, to: 5.0, step: 0.5}
