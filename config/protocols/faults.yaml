# Fault and bad-input run (issue: running graph): a NaN load, a load far beyond MVC,
# activations of the wrong length, and a burst of 1000 loads in one second. Every node must
# stay up, each case must be visible in the bag and nothing recorded may be lost.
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
  - label: bad_activations
    bad_activations: 257
    hold: 0.6
  - label: burst_1000
    force: [40.0, 10.0, 0.0]
    moment: [0.0, 0.0, 0.5]
    hold: 1.2
    burst: 1000
