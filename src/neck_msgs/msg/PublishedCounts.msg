# What one node has published so far, per topic (on /neck/published_counts, about every
# second and once more when it stops). The bag holds these, so a run's completeness check
# (sent vs recorded per topic) needs no log text.
builtin_interfaces/Time stamp  # wall clock at publication
string node                    # fully qualified node name
string[] topics                # resolved topic names
uint64[] counts                # messages published on each topic so far
