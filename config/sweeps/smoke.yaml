# A handful of variants for the test suite and a first try: python -m neck_bringup.sweep
# config/sweeps/smoke.yaml (about 15 s on 2 cores, most of it Ray's start).
name: smoke
description: nominal, sigma_max +-10 %, and the atlas static model (MVC and moment arms)
sampling:
  method: one_at_a_time
parameters:
  sigma_max: {nominal: 7.0e5, low: 6.3e5, high: 7.7e5}   # [Pa] de Bruijn 2016 Table 2 +-10 %
  static_model: {nominal: paper, values: [atlas]}
outputs: [mvc, moment_arms]
