# A Monte Carlo population (Latin hypercube) of necks: PCSA per muscle group and the joint
# centres' antero-posterior positions spread as stated below; MVC against experiments.
#  * ICR: SD 2.3 mm per joint, from Anderst et al. 2013 (20 subjects): the 95 % CI of the mean
#    anterior position is about +-1.0 mm, so SD = 1.0 mm * sqrt(20) / 1.96 = 2.3 mm
#    (shared/data/validation/icr_anderst2013.csv; the upper joint takes the same SD).
#  * PCSA: coefficient of variation 25 % per muscle group, independent groups (estimate: the
#    project has no open per-muscle inter-subject SD; HYOID and VIVA+ areas of the same
#    muscle differ by more than that, docs/static_model/strength_rules.md), clipped to
#    0.4-1.6.
name: population
description: 200 necks, Latin hypercube, seed 1.
sampling:
  method: latin_hypercube
  count: 200
  seed: 1
parameters:
  pcsa_scale.sternocleidomastoid: &pcsa {distribution: normal, mean: 1.0, sd: 0.25, low: 0.4, high: 1.6}
  pcsa_scale.longus_colli: *pcsa
  pcsa_scale.longus_capitis: *pcsa
  pcsa_scale.scalenus_anterior: *pcsa
  pcsa_scale.scalenus_medius: *pcsa
  pcsa_scale.scalenus_posterior: *pcsa
  pcsa_scale.trapezius: *pcsa
  pcsa_scale.levator_scapulae: *pcsa
  pcsa_scale.splenius_capitis: *pcsa
  pcsa_scale.splenius_cervicis: *pcsa
  pcsa_scale.semispinalis_capitis: *pcsa
  pcsa_scale.semispinalis_cervicis: *pcsa
  pcsa_scale.multifidus_cervicis: *pcsa
  pcsa_scale.longissimus_capitis: *pcsa
  pcsa_scale.longissimus_cervicis: *pcsa
  pcsa_scale.obliquus_capitis_inferior: *pcsa
  pcsa_scale.rectus_capitis_posterior_major: *pcsa
  icr_shift_ap.T1_C7: &icr {distribution: normal, mean: 0.0, sd: 0.0023, low: -0.007, high: 0.007}
  icr_shift_ap.C7_C6: *icr
  icr_shift_ap.C6_C5: *icr
  icr_shift_ap.C5_C4: *icr
  icr_shift_ap.C4_C3: *icr
  icr_shift_ap.C3_C2: *icr
  icr_shift_ap.C2_C0: *icr
outputs: [mvc]
