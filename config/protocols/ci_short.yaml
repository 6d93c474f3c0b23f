# Short bag-recorded validation run for CI: four directions at 50 % MVC and one at MVC.
protocol: ci_short
variant: full
settle: 0.5
expand:
  directions: [flexion, extension, lateral_left, axial_rotation_right]
  fractions: [0.5]
  hold: 1.2
steps:
  - label: extension_100
    direction: extension
    fraction: 1.0
    hold: 1.2
