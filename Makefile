# The README's commands. `make test`, `make demo` and `make bench` set everything up on a fresh Debian 12.
BUILD_DIR ?= build
JOBS ?= $(shell nproc)
BUILD_TYPE ?= Release
CMAKE_FLAGS ?=
CTEST_FLAGS ?=
# make fuzz: each target this long (the goal is 10 million executions or 30 minutes each).
FUZZ_SECONDS ?= 60
FUZZ_DIR ?= build-fuzz
SANITIZE_DIR ?= build-sanitize
TSAN_DIR ?= build-tsan
LINT_DIR ?= build-lint

.PHONY: all deps configure build test demo verify bench fuzz sanitize tsan crash faults install clean format format-check lint

all: build

deps:
	scripts/install-deps

configure: deps
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS) $(CTEST_FLAGS)

demo: build
	scripts/demo $(BUILD_DIR)

# The acceptance test after VDI/VDE 2634-2 on the full simulated rig (scripts/verify-sim).
verify: build
	scripts/verify-sim $(BUILD_DIR)

bench: build
	cmake --build $(BUILD_DIR) --target bench_all -j $(JOBS)
	scripts/run-benchmarks $(BUILD_DIR)

# libFuzzer targets built with clang's ASan + UBSan, each run FUZZ_SECONDS (scripts/run-fuzz).
fuzz:
	scripts/install-deps --fuzz
	CXX=clang++-16 cmake -S . -B $(FUZZ_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DTOILE_FUZZ=ON -DTOILE_BUILD_BENCH=OFF -DTOILE_WERROR=OFF
	cmake --build $(FUZZ_DIR) --target fuzz_all -j $(JOBS)
	scripts/run-fuzz $(FUZZ_DIR) $(FUZZ_SECONDS)

# The whole suite under ASan + UBSan (stopping at the first report).
sanitize: deps
	cmake -S . -B $(SANITIZE_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DTOILE_SANITIZE=address -DTOILE_BUILD_BENCH=OFF
	cmake --build $(SANITIZE_DIR) -j $(JOBS)
	cd $(SANITIZE_DIR) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j $(JOBS) \
	  --timeout 1800 $(CTEST_FLAGS)

# The daemon's and the drivers' tests under ThreadSanitizer (not the whole demo: hours there).
tsan: deps
	cmake -S . -B $(TSAN_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DTOILE_SANITIZE=thread -DTOILE_BUILD_BENCH=OFF
	cmake --build $(TSAN_DIR) -j $(JOBS)
	cd $(TSAN_DIR) && TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:suppressions=$(CURDIR)/tests/tsan.supp \
	  ctest --output-on-failure -j $(JOBS) --timeout 1800 -R '^(daemon|drivers)/' -E 'Demo\.' \
	  $(CTEST_FLAGS)

# A small simulated scan killed with SIGKILL at 100 random moments and resumed (the suite: 12).
crash: build
	cd $(BUILD_DIR) && TOILE_CRASH_KILLS=100 ctest --output-on-failure -R 'daemon/Crash\.'

# Every k of every file-system call of a small simulated scan failed in turn, and resumed (the
# suite: each call's first, middle and last). Not through CTest, whose 600 s limit it exceeds.
faults: build
	cd $(BUILD_DIR)/tests/daemon && TOILE_FAULT_SWEEP=all ./toile_daemon_tests --gtest_filter='Faults.*'

# The programs, libraries, the systemd unit, the udev rules and the docs under PREFIX.
install: build
	cmake --install $(BUILD_DIR) $(if $(PREFIX),--prefix $(PREFIX))

format:
	git ls-files '*.h' '*.cc' | xargs clang-format -i

# Every tracked source as clang-format (.clang-format) writes it: CI runs this before the tests.
format-check: deps
	git ls-files '*.h' '*.cc' | xargs clang-format --dry-run --Werror

# clang-tidy 16 over every translation unit of the libraries, tools, benchmarks and tests (not
# tests/build/'s probes, which must fail to compile), warnings as errors: .clang-tidy holds the
# checks and why some are left out. Configures a clang build for its compile commands; builds
# nothing.
lint:
	scripts/install-deps --lint
	CXX=clang++-16 cmake -S . -B $(LINT_DIR) -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTOILE_WERROR=OFF > /dev/null
	run-clang-tidy-16 -p $(LINT_DIR) -j $(JOBS) -quiet \
	  '^$(CURDIR)/(?!tests/build/)(acquisition|bench|calibration|core|daemon|drivers|processing|render|sim|tests)/'

clean:
	rm -rf $(BUILD_DIR)
