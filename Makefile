# cdpc_ros: the two commands of the README are `make demo` and `make test`.
.PHONY: setup test check demo bench lint docs clean

setup:
	@bash scripts/setup.sh

test: setup
	@bash scripts/run_tests.sh $(PYTEST_ARGS)

# the edit loop: the linters and the tests that need no ROS graph and no running crane
CHECK_TESTS = test/test_lint.py test/test_docs.py test/model test/timing \
	test/planning/test_controller.py test/planning/test_motion.py test/planning/test_path_check.py \
	test/calibration/test_stills.py test/ros/test_conversions.py test/ros/test_frames.py \
	test/canopen_master/test_canopen_units.py test/canopen_master/test_tpdo_labels.py \
	test/bridge_core/test_follower.py test/bridge_core/test_trajectory.py test/sim/test_observer.py

check: setup
	@bash scripts/run_tests.sh -q $(CHECK_TESTS)

demo: setup
	@bash scripts/with_env.sh python -m cdpc_ros.client.demo $(DEMO_ARGS)

lint: setup
	@bash scripts/with_env.sh python -m pytest -q test/test_lint.py test/test_docs.py

docs: setup
	@bash scripts/with_env.sh python scripts/generated_docs.py

bench: setup
	@bash scripts/with_env.sh python -m bench.run_all $(BENCH_ARGS)

clean:
	rm -rf build install log .venv .ros2-tools
