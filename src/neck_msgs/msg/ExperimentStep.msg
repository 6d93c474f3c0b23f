# A protocol step starts (neck_bringup experiment, on /neck/experiment_step).
std_msgs/Header header  # stamp: simulated time at which the step starts
string label            # the step's label from the protocol file (at most 80 characters)
uint32 index            # 0 for the settle phase, then 1..count
uint32 count            # number of steps of the protocol
float64 hold            # [s] simulated time the step lasts
