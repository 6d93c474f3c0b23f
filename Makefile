# The neck project's two entry points (see README). Both do the full set-up themselves.
SHELL := /bin/bash
.PHONY: bootstrap test validate lint clean

bootstrap:
	ros2_ws/bootstrap.sh

test: bootstrap
	ros2_ws/test.sh

validate: bootstrap
	ros2_ws/validate.sh

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
