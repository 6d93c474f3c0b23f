# The neck project's two entry points (see README). Both do the full set-up themselves.
SHELL := /bin/bash
.PHONY: bootstrap test validate sweep studies lint clean

bootstrap:
	ros2_ws/bootstrap.sh

test: bootstrap
	ros2_ws/test.sh

validate: bootstrap
	ros2_ws/validate.sh

# A parameter sweep on Ray, local by default: make sweep SWEEP=config/sweeps/<name>.yaml
sweep: bootstrap
	ros2_ws/sweep.sh $(SWEEP) $(SWEEP_ARGS)

# The studies of docs/studies: every sweep of config/sweeps/ but smoke, then the report.
studies: bootstrap
	for name in one_at_a_time sigma_max icr_shift population dynamic_check; do \
	  ros2_ws/sweep.sh config/sweeps/$$name.yaml || exit 1; done
	source ros2_ws/env.sh && python -m neck_bringup.sweep_studies

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
