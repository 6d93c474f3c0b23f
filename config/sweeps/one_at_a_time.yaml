# One-at-a-time sensitivity of MVC (both equilibrium variants), the T1-C7-only to full
# reduction and the moment arms (Ackland 2011): each parameter to its low and high value with
# all others at the model's own. Report: python -m neck_bringup.sweep_studies.
name: one_at_a_time
description: >
  sigma_max and the PCSA of the main muscle groups +-20 %; every joint centre of the paper's
  static model 2 mm anterior and posterior (about one SD of Anderst 2013, see population.yaml);
  the PCSA source and the 24-DOF static model as alternatives.
sampling:
  method: one_at_a_time
parameters:
  sigma_max: {nominal: 7.0e+5, low: 5.6e+5, high: 8.4e+5}    # [Pa] de Bruijn 2016 Table 2
  pcsa_scale.sternocleidomastoid: {low: 0.8, high: 1.2}
  pcsa_scale.longus_colli: {low: 0.8, high: 1.2}
  pcsa_scale.longus_capitis: {low: 0.8, high: 1.2}
  pcsa_scale.scalenus_anterior: {low: 0.8, high: 1.2}
  pcsa_scale.scalenus_medius: {low: 0.8, high: 1.2}
  pcsa_scale.trapezius: {low: 0.8, high: 1.2}
  pcsa_scale.levator_scapulae: {low: 0.8, high: 1.2}
  pcsa_scale.splenius_capitis: {low: 0.8, high: 1.2}
  pcsa_scale.semispinalis_capitis: {low: 0.8, high: 1.2}
  pcsa_scale.semispinalis_cervicis: {low: 0.8, high: 1.2}
  pcsa_scale.multifidus_cervicis: {low: 0.8, high: 1.2}
  pcsa_scale.obliquus_capitis_inferior: {low: 0.8, high: 1.2}
  icr_shift_ap.T1_C7: {low: -0.002, high: 0.002}              # [m], + anterior
  icr_shift_ap.C7_C6: {low: -0.002, high: 0.002}
  icr_shift_ap.C6_C5: {low: -0.002, high: 0.002}
  icr_shift_ap.C5_C4: {low: -0.002, high: 0.002}
  icr_shift_ap.C4_C3: {low: -0.002, high: 0.002}
  icr_shift_ap.C3_C2: {low: -0.002, high: 0.002}
  icr_shift_ap.C2_C0: {low: -0.002, high: 0.002}
  strength_rule: {nominal: hyoid, values: [hyoid_plus60, vivaplus]}
  static_model: {nominal: paper, values: [atlas]}
outputs: [mvc, moment_arms]
