# Comparison of the dynamic (MuJoCo) model's steady-state isometric head load with the load
# that the static model predicts for the same activations (de Bruijn et al. 2016, section 7).
#
# All wrenches: load the head applies to the environment (the fixture), at the head centre of
# gravity, in the T1 frame axes (x anterior, y left, z superior); forces in N, moments in N m.
# header.stamp: simulated time at which steady state was reached.

std_msgs/Header header

string label                                  # protocol step, e.g. "flexion_mvc"
geometry_msgs/Wrench requested_load           # [N, N m] load asked of the allocator
geometry_msgs/Wrench static_model_load        # [N, N m] load the static model delivers
geometry_msgs/Wrench measured_load            # [N, N m] steady-state load of the dynamic model

# Deviation of measured from static, per axis, in the order fx fy fz mx my mz [N or N m].
float64[6] deviation
# |measured - static| / |static| of the force (first) and moment (second) parts [-].
float64 relative_force_deviation
float64 relative_moment_deviation
# Relative deviation of the component along the requested direction [-]
float64 relative_deviation

float64 settling_time                         # [s] sim time from activation change to steady state
bool settled                                  # false when the window ran out first
bool passed                                   # relative_deviation within tolerance
float64 tolerance                             # [-] pass threshold on relative_deviation
string note                                   # e.g. "allocator gap 0.4 s", "INFEASIBLE"
