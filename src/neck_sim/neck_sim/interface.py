"""
The graph's interface in one place: namespace, topic and service names, node names, frames.

Names are relative: every node of the project starts in DEFAULT_NAMESPACE (/neck), so
`neck_simulator` publishes `/neck/head_wrench`; `--ros-args -r __ns:=/neck2` moves a whole
second neck to `/neck2/...` without touching anything else. Only /clock is global (ROS
time); a second neck on simulated time remaps it (`-r /clock:=clock`, i.e. /neck2/clock,
for all of its nodes). `resolve(name)` gives the names a default-namespace graph uses (for
bags and reports). QoS profiles are in neck_sim.node_support (they need rclpy). No rclpy
here.
"""

DEFAULT_NAMESPACE = 'neck'

# Topics, relative to the node's namespace.
DESIRED_HEAD_LOAD = 'desired_head_load'  # geometry_msgs/WrenchStamped, head on environment
MUSCLE_ACTIVATIONS = 'muscle_activations'  # neck_msgs/MuscleActivations
HEAD_WRENCH = 'head_wrench'  # geometry_msgs/WrenchStamped, load on the fixture
JOINT_STATES = 'joint_states'  # sensor_msgs/JointState, the 48 neck DOF
SIM_EVENTS = 'sim_events'  # std_msgs/String
STEADY_STATE_COMPARISON = 'steady_state_comparison'  # neck_msgs/SteadyStateComparison
EXPERIMENT_STEP = 'experiment_step'  # std_msgs/String, the protocol step's label
RECORDER_STATUS = 'recorder_status'  # neck_msgs/RecorderStatus
PUBLISHED_COUNTS = 'published_counts'  # neck_msgs/PublishedCounts, every node's bookkeeping
CLOCK = '/clock'  # rosgraph_msgs/Clock, global

# Services.
COMPUTE_MVC = 'compute_mvc'  # neck_msgs/ComputeMvc, of the allocator
# The simulator's own (private: ~/pause -> /neck/neck_simulator/pause).
SIM_PAUSE, SIM_RESUME, SIM_RESET, SIM_STEP = '~/pause', '~/resume', '~/reset', '~/step'
SIM_RUN_UNTIL = '~/run_until'

# Node names (the keys of config/*.yaml, written /**/NAME so they apply in any namespace).
SIMULATOR = 'neck_simulator'
ALLOCATOR = 'neck_muscle_allocator'
VALIDATOR = 'validator'
EXPERIMENT = 'experiment'
RECORDER = 'recorder'

# Frames (one coordinate frame for the whole project: T1 origin, x anterior, y left,
# z superior; loads are given at one of two points of it).
FRAME_HEAD_COG = 'head_cog'  # at the head centre of gravity
FRAME_T1 = 't1'  # at the T1 origin


def resolve(name, namespace='/' + DEFAULT_NAMESPACE):
    """Return the absolute name of a relative topic or service `name` in `namespace`."""
    if name.startswith('/'):
        return name
    return namespace.rstrip('/') + '/' + name
