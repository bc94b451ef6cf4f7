# efw_ros: one-command set-up, tests and the paper's scenario end to end.
#   make setup   .venv (Python 3.11) with the ROS 2 Jazzy wheels, efw_ros installed (data files and
#                ament index entry included), test tools, and CalculiX (Debian calculix-ccx).
#   make test    set-up if needed, then the import contracts (lint-imports), ruff and the whole
#                test suite; any of them failing fails the target.
#   make lint    the import contracts and ruff only.
#   make demo    set-up if needed, then the paper's scenario through the real nodes into out/demo/.
#   make bench   the benchmark scripts under bench/.
PYTHON ?= python3.11
VENV   := .venv
VPY    := $(VENV)/bin/python
DEPS   := $(VENV)/.efw-deps
STAMP  := $(VENV)/.efw-installed
SRC    := $(shell find efw_ros config launch urdf rviz -type f \( -name '*.py' -o -name '*.yaml' -o -name '*.urdf' -o -name '*.rviz' \) 2>/dev/null) \
          setup.py setup.cfg package.xml resource/efw_ros

# Discovery stays on this machine; every run gets its own domain and log directory.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell shuf -i 1-101 -n 1)
export ROS_LOG_DIR ?= $(shell mktemp -d /tmp/efw_ros_log.XXXXXX)

.PHONY: setup lint test demo bench clean
setup: $(STAMP)

$(DEPS): requirements-ros.txt requirements-dev.txt
	@command -v ccx >/dev/null 2>&1 || { \
	  echo "installing CalculiX (calculix-ccx)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq calculix-ccx >/dev/null; }
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip setuptools wheel
	$(VPY) -m pip install -q -r requirements-ros.txt -r requirements-dev.txt numpy scipy PyYAML matplotlib rosbags
	@touch $@

$(STAMP): $(DEPS) $(SRC)
	$(VPY) -m pip install -q --no-deps --no-build-isolation --force-reinstall .
	@rm -rf build efw_ros.egg-info
	@touch $@

lint: setup
	$(VENV)/bin/lint-imports
	$(VENV)/bin/ruff check .

test: lint
	$(VPY) -m pytest test

demo: setup
	$(VPY) -m efw_ros.cli demo

bench: setup
	@for b in bench/[!_]*.py; do echo "== $$b"; $(VPY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log out .pytest_cache
