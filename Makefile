# cdpc_ros: the two commands of the README are `make demo` and `make test`.
.PHONY: setup test demo bench lint docs clean

setup:
	@bash scripts/setup.sh

test: setup
	@bash scripts/run_tests.sh $(PYTEST_ARGS)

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
