# Activations and forces of the neck's Hill-type muscle segments, as solved by the allocator
# for one requested head load (de Bruijn et al. 2016, Multibody Syst Dyn 36:339, Eqs. 8-9).
#
# Array rules (as in sensor_msgs/JointState):
#  * name, activation and force are parallel arrays: element i of each refers to the same
#    segment. All three have the same length, normally the model's 258 segments; a receiver
#    refuses a message whose lengths differ, whose names are unknown or repeated, or whose
#    numbers are not finite.
#  * activation is dimensionless in [0, 1]; force is the contractile-element force at the
#    neutral length, F_CE = activation * sigma_max * PCSA * f_L(l_0 / l_opt), in newtons.
#
# header.stamp: time of the request this answers (sim time when use_sim_time is set).
# header.frame_id: frame of requested_head_load, the head centre of gravity with axes of the
# T1 frame (x anterior, y left, z superior).

# Solver status
uint8 STATUS_OK = 0
# The load is beyond the model's strength: the activations are those of the largest feasible
# load along the same direction (feasible_scale * requested_head_load).
uint8 STATUS_INFEASIBLE = 1
# The request was refused (NaN, infinite or malformed load); activations are all zero.
uint8 STATUS_INVALID_INPUT = 2
# The solver failed on a valid request; activations are all zero.
uint8 STATUS_SOLVER_ERROR = 3
# Not solved: a newer load arrived first and the allocator keeps only the latest
# (load_policy keep_latest); name, activation and force are empty. Every load is answered.
uint8 STATUS_SKIPPED = 4

std_msgs/Header header

string[] name                 # segment names, e.g. "sternocleidomastoid_sternal_r"
float64[] activation          # [-], 0..1
float64[] force               # [N], contractile force of each segment

geometry_msgs/Wrench requested_head_load  # [N, N m] load the head applies to the environment,
                                          # at the head COG
uint8 status                  # one of STATUS_*
string status_message         # human-readable reason, empty when STATUS_OK
float64 feasible_scale        # [-] share of the requested load that was met (1.0 when OK)
float64 cost                  # value of the load-sharing cost J (units: neck_muscle_allocator README)
float64 equilibrium_residual  # [N m] max over enforced rows of |R^T F - M_des + M_pas|
float64 solve_time            # [s] wall-clock time of the solve
