# 48 cells on the bundled corridor: Delta x dFactor x seed x planner x belief, 200 simulated runs
# per solved cell (docs/sweep.md).  tmpgen sweep benchmarks/sweeps/corridor48.yaml -o out/sweep48
runs: 200
timeout: 60
grid:
  scenario: corridor
  delta: [0.5, 1.0]
  dfactor: [1, 2]
  poses: 40
  seed: [0, 1, 2]
  planner: [exact, enhsp]
  flavour: numeric
  belief: [covariance, trace]
