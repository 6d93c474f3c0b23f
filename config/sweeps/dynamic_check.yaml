# One-at-a-time sensitivity of the static-vs-dynamic agreement (neck_bringup.static_dynamic
# on four 50 % MVC steps per variant, about 10 s each): fixture, static model, ligament
# slack, strength, joint centres.
name: dynamic_check
description: the in-process verification under the parameters that could explain it.
sampling:
  method: one_at_a_time
parameters:
  fixture: {nominal: rigid, values: [vertical_free]}
  static_model: {nominal: paper, values: [atlas]}
  ligament_slack_scale: {low: 0.5, high: 1.5}
  sigma_max: {nominal: 7.0e+5, low: 5.6e+5, high: 8.4e+5}
  icr_shift_ap.all: {low: -0.002, high: 0.002}
outputs: [mvc, static_dynamic]
static_dynamic: {steps: [flexion, extension, lateral_left, axial_rotation_left], fraction: 0.5,
                 hold: 1.0, settle: 0.2}
