# The README's commands. Each installs what is missing (Debian packages), configures, builds,
# then runs the main job (`make run`) or every test (`make test`).
BUILD_DIR ?= build
BUILD_TYPE ?= Release
JOBS ?= $(shell nproc)
# Medians of repeated runs: single runs scatter by tens of per cent on a shared machine.
BENCH_ARGS ?= --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
CMAKE_FLAGS ?=
PYTHON ?= /usr/bin/python3
IBRSIM := $(BUILD_DIR)/bin/ibrsim
PAPER_CASES := $(wildcard cases/paper/*.toml)

# Fuzzing (tests/fuzz/README.md): clang with libFuzzer, ASan and UBSan in a build of its own.
FUZZ_BUILD_DIR ?= $(BUILD_DIR)-fuzz
FUZZ_TARGETS ?= reader analyze overrides matpower sweep
FUZZ_SECONDS ?= 600
FUZZ_CI_SECONDS ?= 60
FUZZ_TIMEOUT_S ?= 30
FUZZ_RSS_MB ?= 2048
FUZZ_ENV = FUZZ_JOBS=$(JOBS) FUZZ_TIMEOUT_S=$(FUZZ_TIMEOUT_S) FUZZ_RSS_MB=$(FUZZ_RSS_MB)

.PHONY: all deps configure build run validate figures test test-sanitize bench format clean bench-peers bench-scaling \
        fuzz-build fuzz fuzz-ci

all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j $(JOBS)

# The main job: the paper's Case 1 with both LVRT strategies and a comparison table; then the
# Section III analysis of every paper case, docs/VALIDATION.md regenerated from the output, and
# Case 1's figure.
run: build
	@$(PYTHON) scripts/run_case1.py $(IBRSIM) out
	@echo
	@echo "Section III voltage-angle coupling analysis of the paper's cases:"
	@$(PYTHON) scripts/analysis_table.py $(IBRSIM) $(PAPER_CASES) \
	  cases/paper/case1.toml@converter.gfl.lvrt.strategy=decoupled \
	  cases/paper/case2.toml@converter.gfl.pll.kp=200
	@echo
	@$(PYTHON) scripts/validate.py $(IBRSIM)
	@PYTHONPATH=$(BUILD_DIR)/python $(PYTHON) -m ibrsim.figures out/figures --only fig13 | sed 's/^wrote /Case 1 figure (Fig. 13): /'

# The paper's figures (Figs. 3, 6, 7, 8, 12, 13, 14, 15, 17) as PNG and SVG in out/figures.
figures: build
	@PYTHONPATH=$(BUILD_DIR)/python $(PYTHON) -m ibrsim.figures out/figures

# docs/VALIDATION.md: the paper's numbers beside ours, from the simulator's own output.
validate: build
	@$(PYTHON) scripts/validate.py $(IBRSIM)

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

# The unit and CLI tests once more, built with AddressSanitizer and UndefinedBehaviorSanitizer.
test-sanitize: deps
	@cmake -S . -B $(BUILD_DIR)-sanitize -G Ninja -DCMAKE_BUILD_TYPE=Debug -DIBRSIM_SANITIZE=ON >/dev/null
	@cmake --build $(BUILD_DIR)-sanitize -j $(JOBS)
	@cd $(BUILD_DIR)-sanitize && LSAN_OPTIONS=suppressions=$(CURDIR)/tests/sanitizers/lsan.supp \
	  ctest --output-on-failure -j $(JOBS) -L "unit|cli|robustness"

# Benchmarks (Google Benchmark), Release build with the bench target.
bench: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=Release -DIBRSIM_BUILD_BENCH=ON >/dev/null
	@cmake --build $(BUILD_DIR) -j $(JOBS) --target ibrsim_bench
	@$(BUILD_DIR)/bin/ibrsim_bench $(BENCH_ARGS)

# ibrsim beside its independent peers (ngspice, SciPy) on the same circuits, interleaved
# repetitions, minima and ratios (docs/PERFORMANCE.md).
PEER_REPS ?= 5
bench-peers: build
	@$(PYTHON) bench/peers.py $(IBRSIM) --reps $(PEER_REPS)

# The RMS engine's cost per step from case9 to case13659pegase (docs/PERFORMANCE.md): a table,
# and the log-log plot with its fitted slope in docs/figures/rms_scaling.png.
bench-scaling: build
	@$(PYTHON) bench/rms_scaling.py $(IBRSIM) docs/figures/rms_scaling.png

# The fuzz programs (tests/fuzz/fuzz_*.cc), Debug (asserts on) at -O1.
fuzz-build: deps
	@CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=Debug \
	  -DCMAKE_CXX_FLAGS_DEBUG= -DIBRSIM_FUZZ=ON -DIBRSIM_BUILD_PYTHON=OFF \
	  -DIBRSIM_BUILD_BENCH=OFF -DIBRSIM_BUILD_TESTS=OFF >/dev/null
	@cmake --build $(FUZZ_BUILD_DIR) -j $(JOBS) --target ibrsim_fuzz

# The long campaign: FUZZ_SECONDS per target, JOBS targets at once, going on after findings;
# new inputs kept in tests/fuzz/corpus/<target>/, findings in $(FUZZ_BUILD_DIR)/fuzz/artifacts/.
fuzz: fuzz-build
	@$(FUZZ_ENV) tests/fuzz/run.sh campaign $(FUZZ_BUILD_DIR) $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# CI's short run: FUZZ_CI_SECONDS per target, all at once, from a scratch copy of the corpus;
# fails on a finding (crash, sanitizer report, input slower than FUZZ_TIMEOUT_S, more than
# FUZZ_RSS_MB MB).
fuzz-ci: fuzz-build
	@$(FUZZ_ENV) FUZZ_JOBS=$(words $(FUZZ_TARGETS)) tests/fuzz/run.sh ci $(FUZZ_BUILD_DIR) $(FUZZ_CI_SECONDS) $(FUZZ_TARGETS)

format:
	@clang-format -i $$(git ls-files '*.cc' '*.h')

clean:
	rm -rf $(BUILD_DIR) $(BUILD_DIR)-sanitize $(FUZZ_BUILD_DIR)
