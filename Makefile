# Quick start: `make reproduce` and `make test`; both create .venv on first use.
# python3.11 (the interpreter of constraints.txt's numbers) when there is one, else python3 (>= 3.11)
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PLUGIN := $(VENV)/.plugin-installed

.PHONY: reproduce test wheel test-wheel browser pictures venv calibrate clean

# the exact versions of the reported numbers (constraints.txt); pyproject.toml declares lower bounds only
# (tools/heartbeat.py says every 5 s that a silent step is still working, and how long it has taken)
HEARTBEAT := $(PYTHON) tools/heartbeat.py

# the step engine's build requirements (pyproject.toml's [build-system]), with cmake and ninja from pip, go into
# the venv first: the engine is then built against the venv's own pinocchio (no second copy in a build env);
# auditwheel and patchelf (`make wheel`) come with them
BUILD_REQS = $(shell $(PYTHON) -c "import tomllib; print(' '.join(repr(r) for r in tomllib.load(open('pyproject.toml', 'rb'))['build-system']['requires']))")
# rcmbench's dependencies with the extras the tests use (pyproject.toml's [project]): installed by one pip while
# another compiles the engine (the install is one core unpacking wheels, the compile two: together they take
# the longer of the two instead of their sum); the editable install itself then needs none (--no-deps)
EXTRAS := test,bench,dask,video,search
DEPS = $(shell $(PYTHON) -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; print(' '.join(repr(r) for r in p['dependencies'] + [r for e in '$(EXTRAS)'.split(',') for r in p['optional-dependencies'][e]]))")
ENGINE_SOURCES := CMakeLists.txt $(wildcard cmake/*.cmake cpp/*/*.cpp cpp/*/*.hpp cpp/*/*/*.cpp cpp/*/*/*.hpp)

$(STAMP): pyproject.toml constraints.txt $(ENGINE_SOURCES)
	@echo "setting up $(VENV): rcmbench, its C++ step engine and its pinned dependencies (first time: about 1.5-3 min on 2 cores)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(HEARTBEAT) "upgrading pip" -- $(BIN)/python -m pip install --quiet --upgrade pip
	$(HEARTBEAT) "installing the engine's build requirements" -- \
	  $(BIN)/python -m pip install --quiet -c constraints.txt $(BUILD_REQS) cmake ninja auditwheel patchelf
	$(HEARTBEAT) "installing rcmbench's dependencies" -- $(BIN)/python -m pip install --quiet -c constraints.txt $(DEPS) & \
	  deps=$$!; \
	  $(HEARTBEAT) "compiling the step engine (C++), beside that" -- \
	    $(BIN)/python -m pip install --quiet -c constraints.txt --no-build-isolation --no-deps -e .; built=$$?; \
	  wait $$deps; got=$$?; test $$built = 0 && test $$got = 0
	touch $(STAMP)

# the example plug-in (examples/plugin): installed for the tests, which cover it like a bundled method
$(PLUGIN): examples/plugin/pyproject.toml $(STAMP)
	$(HEARTBEAT) "installing the example plug-in" -- $(BIN)/python -m pip install --quiet --no-deps -e examples/plugin
	touch $(PLUGIN)

venv: $(STAMP)

reproduce: $(STAMP)
	$(BIN)/rcmbench reproduce --out results

ROBOTS := ur10 panda xarm7

calibrate: $(STAMP)
	$(BIN)/rcmbench calibrate --out src/rcmbench/data/scenes/paper.toml
	for r in $(ROBOTS); do $(BIN)/rcmbench calibrate --robot $$r --out src/rcmbench/data/scenes/paper_$$r.toml || exit 1; done

# the browser tests' Chromium and ChromeDriver, from Debian (skipped with a message where that is impossible)
browser:
	$(HEARTBEAT) "the browser tests' chromium (Debian's, once)" -- .ci/install-browser

# the suite on TEST_WORKERS processes (pytest-xdist; a test file stays on one worker, its fixtures built once)
TEST_WORKERS ?= 2

test: $(STAMP) $(PLUGIN) browser
	@echo "running the test suite on $(TEST_WORKERS) processes (about 5-7 min)"
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# the README's picture (docs/images/readme.png): a replay frame beside a report figure, both made afresh
pictures: $(STAMP) browser
	$(BIN)/python docs/make_pictures.py

# the wheels, in dist/: rcmbench's with its compiled step engine, repaired by auditwheel into the manylinux wheel
# of this machine's glibc (the policy auditwheel finds for it), and the example plug-in's (pure Python).
# rcmbench's is built like the venv's editable install (same build requirements and build directory: only
# what changed is compiled); the plug-in's with its own build requirements (setuptools, in pip's isolated env)
DIST := dist
wheel: $(STAMP)
	rm -rf build/dist $(DIST)/rcmbench-*.whl $(DIST)/rcmbench_example_plugin-*.whl
	$(HEARTBEAT) "building rcmbench's wheel (the step engine: only what changed is compiled)" -- \
	  $(BIN)/python -m pip wheel --quiet --no-deps --no-build-isolation --wheel-dir build/dist .
	$(HEARTBEAT) "repairing it into a manylinux wheel (auditwheel)" -- \
	  env PATH="$(abspath $(BIN)):$$PATH" $(BIN)/auditwheel repair --plat auto --wheel-dir $(DIST) build/dist/rcmbench-*.whl
	$(HEARTBEAT) "building the example plug-in's wheel" -- \
	  $(BIN)/python -m pip wheel --quiet --no-deps --wheel-dir $(DIST) examples/plugin
	$(BIN)/auditwheel show $(DIST)/rcmbench-*.whl
	ls -l $(DIST)

# the suite against the wheels of `make wheel`, installed in a venv of their own (not the editable tree) with no
# compiler: CC and CXX are /bin/false and every package is taken as a wheel (--only-binary :all:), so nothing can
# be built from source; the venv then has rcmbench from site-packages and none of the engine's build tools
WHEEL_VENV := .venv-wheel
define WHEEL_VENV_CHECK
import importlib.metadata as md, rcmbench
assert 'site-packages' in rcmbench.__file__, rcmbench.__file__
tools = [d for d in ('cmake', 'ninja', 'nanobind', 'scikit-build-core') if any(md.distributions(name=d))]
assert not tools, f'build tools in the wheel venv: {tools}'
print('testing', rcmbench.__file__)
endef
export WHEEL_VENV_CHECK
test-wheel: wheel browser
	rm -rf $(WHEEL_VENV)
	$(PYTHON) -m venv $(WHEEL_VENV)
	$(HEARTBEAT) "installing the wheels and their dependencies into $(WHEEL_VENV), with no compiler" -- \
	  env CC=/bin/false CXX=/bin/false $(WHEEL_VENV)/bin/python -m pip install --quiet -c constraints.txt \
	  --only-binary :all: "$$(ls $(DIST)/rcmbench-*.whl)[$(EXTRAS)]" $(DIST)/rcmbench_example_plugin-*.whl
	$(WHEEL_VENV)/bin/python -c "$$WHEEL_VENV_CHECK"
	@echo "running the test suite against the wheel on $(TEST_WORKERS) processes"
	$(WHEEL_VENV)/bin/python -m pytest -q -p no:cacheprovider -n $(TEST_WORKERS) --dist loadfile

clean:
	rm -rf $(VENV) $(WHEEL_VENV) $(DIST) results .pytest_cache
