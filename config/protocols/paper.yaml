# The verification protocol of de Bruijn et al. 2016 (Multibody Syst Dyn 36:339), section 7:
# MVC and 50 % MVC in the eight horizontal directions and axial rotation both ways, full
# spinal equilibrium. MVC values come from the allocator's exact method (/neck/compute_mvc).
# Each hold is 1.2 s of simulated time: the paper simulated 1 s to settle.
protocol: paper_mvc
variant: full
settle: 0.5
expand:
  directions: [flexion, flexion_left, lateral_left, extension_left, extension,
               extension_right, lateral_right, flexion_right, axial_rotation_left,
               axial_rotation_right]
  fractions: [1.0, 0.5]
  hold: 1.2
