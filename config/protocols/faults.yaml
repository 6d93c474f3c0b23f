# Fault and bad-input run (tests/test_fault_run.py): a NaN load, a load five times MVC,
# activations of the wrong length, the allocator killed (by the test, during the
# bad_activations step) and respawned by the runner, and a burst of 1000 loads in one
# second. Every node must stay up, each case must be visible in the bag, and nothing
# recorded may be lost.
protocol: faults
variant: full
settle: 0.5
steps:
  - label: flexion_50
    direction: flexion
    fraction: 0.5
    hold: 1.2
  - label: nan_load
    force: [.nan, 0.0, 0.0]
    moment: [0.0, 0.0, 0.0]
    hold: 1.2
  - label: beyond_mvc
    direction: extension
    fraction: 5.0
    hold: 1.2
  - label: burst_1000
    force: [40.0, 10.0, 0.0]
    moment: [0.0, 0.0, 0.5]
    hold: 1.0
    burst: 1000
  - label: after_burst          # the allocator works off the burst before the kill
    direction: flexion
    fraction: 0.3
    hold: 4.0
  - label: bad_activations
    bad_activations: 257
    hold: 0.6
  - label: during_restart       # the restart takes about 6 s of wall time (1 s respawn
    direction: lateral_left     # delay, 4.5-5 s to listening: 2.5 s of it the duplicate-name
    fraction: 0.5               # check); run as fast as possible the simulation covers up to
    hold: 12.0                  # 1.4 s a wall second, so 8 s once ended before it was back
  - label: recovered
    direction: extension
    fraction: 0.5
    hold: 1.2
