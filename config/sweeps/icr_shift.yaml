# MVC against the antero-posterior position of all joint centres at once (the paper: MVC
# "depends in particular on the anterior-posterior location of the instantaneous joint
# centers of rotation").
name: icr_shift
description: every joint centre of the paper's static model shifted by -6 to +6 mm (x).
sampling:
  method: grid
parameters:
  icr_shift_ap.all: {values: [-0.006, -0.004, -0.002, -0.001, 0.0, 0.001, 0.002, 0.004, 0.006]}
outputs: [mvc, moment_arms]
