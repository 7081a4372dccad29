# The two commands:  make mission  (the paper's mission through the ROS 2 graph: results/paper/)
#                    make test     (the whole test suite)
# Both create .venv/ with everything they need on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
OUT    ?= results/paper
STAMP  := $(VENV)/.installed
# a benchmark's options: make effectiveness ARGS="--quick --out /tmp/e"
ARGS   ?=

.PHONY: mission sim test bench bench-ros bench-exact bench-latency bench-scale compare effectiveness venv clean

venv: $(STAMP)

$(STAMP): setup.py package.xml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python 3.11+ needed, found " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	@touch $@

mission: $(STAMP)
	$(VENV)/bin/angle-coverage-launch --config config/paper.yaml --duration 40 --out $(OUT) --compare

sim: $(STAMP)
	$(VENV)/bin/angle-coverage-sim --config config/paper.yaml --duration 40 --out results/sim --compare

# pytest exits 5 when it collected no test: that is a failure here.
test: $(STAMP)
	@$(PY) -m pytest test; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests: failing"; exit 1; fi; exit $$rc

bench: $(STAMP)
	$(PY) benchmarks/bench_step.py $(ARGS)

bench-ros: $(STAMP)
	$(PY) benchmarks/bench_launch.py $(ARGS)

bench-exact: $(STAMP)
	$(PY) benchmarks/bench_exact.py $(ARGS)

# Late and noisy poses: closest true pair against latency and noise (offline sweep), then
# config/realistic.yaml through the ROS graph: results/latency/. About twelve minutes.
bench-latency: $(STAMP)
	$(PY) benchmarks/latency.py $(ARGS)

# 3, 10, 20 and 50 drones offline and through the ROS graph (grouped and a process per drone):
# step, whole command, real-time factor, memory, bytes per round. About eight minutes.
bench-scale: $(STAMP)
	$(PY) benchmarks/bench_scale.py $(ARGS)

compare: $(STAMP)
	$(PY) benchmarks/compare_controllers.py $(ARGS)

# Every controller over an ensemble of starts per case, against the exposure bound:
# results/effectiveness/ (effectiveness.md, summary.json, fig_J_<case>.png). A few minutes.
effectiveness: $(STAMP)
	$(PY) benchmarks/effectiveness.py $(ARGS)

clean:
	rm -rf $(VENV) results build *.egg-info
