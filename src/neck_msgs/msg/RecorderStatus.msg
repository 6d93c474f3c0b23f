# What a recorder (neck_bringup recorder_node / validator) has matched and written, per topic.
# Published about every 0.2 s (wall clock) on /neck/recorder_status; a run starts once every
# publisher of the run is matched, and a storage error (disk full) is visible while recording.
builtin_interfaces/Time stamp  # wall clock at publication
string[] topics                # the recorded topics
int32[] matched_publishers     # per topic: publishers the recording subscription has matched
uint64[] recorded              # per topic: messages written to the bag so far
uint64[] lost                  # per topic: messages the storage refused (after an error)
string error                   # empty while the bag is healthy; the storage error otherwise
