# The README's commands. Each installs what is missing (Debian packages), configures, builds,
# then runs the main job (`make run`) or every test (`make test`).
BUILD_DIR ?= build
BUILD_TYPE ?= Release
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
PYTHON ?= /usr/bin/python3
IBRSIM := $(BUILD_DIR)/bin/ibrsim
PAPER_CASES := $(wildcard cases/paper/*.toml)

.PHONY: all deps configure build run test test-sanitize format clean

all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j $(JOBS)

# The main job: the Section III analysis of every paper case, as one table.
run: build
	@$(PYTHON) scripts/analysis_table.py $(IBRSIM) $(PAPER_CASES) \
	  cases/paper/case1.toml@converter.gfl.lvrt.strategy=decoupled \
	  cases/paper/case2.toml@converter.gfl.pll.kp=20

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

# The unit and CLI tests once more, built with AddressSanitizer and UndefinedBehaviorSanitizer.
test-sanitize: deps
	@cmake -S . -B $(BUILD_DIR)-sanitize -G Ninja -DCMAKE_BUILD_TYPE=Debug -DIBRSIM_SANITIZE=ON >/dev/null
	@cmake --build $(BUILD_DIR)-sanitize -j $(JOBS)
	@cd $(BUILD_DIR)-sanitize && ctest --output-on-failure -j $(JOBS) -L "unit|cli"

format:
	@clang-format -i $$(git ls-files '*.cc' '*.h')

clean:
	rm -rf $(BUILD_DIR) $(BUILD_DIR)-sanitize
