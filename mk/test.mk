# mk/test.mk: the tests. Included by the Makefile, whose variables it uses.
#
#   make deps            install missing Debian packages and the Python environment
#   make venv            only the Python environment ($(VENV), from requirements.txt)
#   make unit-NAME       build and run the C unit tests against NAME (solution3, lab3):
#                        $(BUILD)/NAME/test_unit from tests/*.c, and, where tests/labN/
#                        has tests, $(BUILD)/NAME-count/test_labN (counting build);
#                        LAB_TESTS=no leaves out the latter
#   make test            everything: deps, every stage and lab, unit tests, the fuzz
#                        regression corpus (make fuzz-replay, mk/fuzz.mk), make check,
#                        make valgrind, pytest
#   make check           sanitizer builds (DEBUG=1) of every solution: unit tests, renders
#                        (one on 3 threads: stage 8's threads under the sanitizers), then
#                        make check-threads
#   make check-threads [TSAN_TARGETS=lab8]
#                        ThreadSanitizer builds (clang) of the threaded stages (in a
#                        handout, the threaded labs): renders on 2, 3 and 8 threads, where
#                        a data race fails the check
#   make valgrind        memcheck of $(BUILD)/solution1/render, good and bad input, and of
#                        the last stage this machine runs on a good render
#
# CRITERION_ARGS goes to every test program (e.g. --json=FILE, --filter='loader/*'); with
# --json=FILE, FILE holds the report of each program, one JSON document after the other.
# PYTEST_ARGS goes to pytest.

CRITERION_ARGS ?=
PYTEST_ARGS ?=
LAB_TESTS ?= yes

TEST_SRC := $(wildcard tests/*.c)
TEST_HDR := $(wildcard tests/*.h)

# The counting build of the lab tests: -count in the variant name, -DCOUNT_FLOPS.
COUNT_VARIANT := $(if $(findstring -count,$(VARIANT)),$(VARIANT),-count$(VARIANT))
COUNT_CFLAGS := $(filter-out -DCOUNT_FLOPS,$(VARIANT_CFLAGS)) -DCOUNT_FLOPS

# SOLUTION_STAGES, LAB_STAGES, RUN_SOLUTIONS and stage_runs come from the Makefile.
RUN_LABS := $(foreach n,$(LAB_STAGES),$(if $(call stage_runs,$(n)),$(n)))
NOT_RUN := $(sort $(foreach n,$(SOLUTION_STAGES) $(LAB_STAGES),\
	$(if $(call stage_runs,$(n)),,$(n))))
SKIP_NOTE := skipped, as this CPU lacks AVX2 and FMA: stage $(NOT_RUN)

# The sanitizer runtimes of gcc 12 and clang 14 cannot start where the kernel randomises
# mappings with more than 28 bits (vm.mmap_rnd_bits = 32: AddressSanitizer:DEADLYSIGNAL,
# ThreadSanitizer's "unexpected memory mapping"), so every sanitizer run goes without
# address randomisation wherever setarch may turn it off.
ARCH := $(shell uname -m)
NO_ASLR := $(shell setarch $(ARCH) -R true 2>/dev/null && echo setarch $(ARCH) -R)
SANITIZER_RUN := $(if $(filter 1,$(DEBUG)),$(NO_ASLR))

# The second program writes its JSON report beside the first's, then appends it.
CRITERION_JSON := $(patsubst --json=%,%,$(filter --json=%,$(CRITERION_ARGS)))
CRITERION_ARGS_2 := $(patsubst --json=%,--json=%.part,$(CRITERION_ARGS))

# lab_tests(N): non-empty when unit-NAME of stage N runs tests/labN
lab_tests = $(if $(filter yes,$(LAB_TESTS)),$(wildcard tests/lab$(1)/*.c))

# The tests' own folders come first on the include path, so that a stage's file can never
# stand in for the tests' harness (labtest.h, testlib.h).
$(foreach n,$(STAGES),$(eval TEST_INCLUDES_$(n) := -Itests/lab$(n) -Itests))

# unit_rules(NAME, SOURCE_DIR, STAGE_NUMBER)
define unit_rules
.PHONY: unit-$(1)
unit-$(1): $(BUILD)/$(1)$(VARIANT)/test_unit \
		$$(if $$(call lab_tests,$(3)),$(BUILD)/$(1)$(COUNT_VARIANT)/test_lab$(3))
	@echo "unit-$(1): tests/*.c against $(2)"
	@rc=0; $(SANITIZER_RUN) $(BUILD)/$(1)$(VARIANT)/test_unit $$(CRITERION_ARGS) || rc=1; \
	if [ -n "$$(call lab_tests,$(3))" ]; then \
	  echo "unit-$(1): tests/lab$(3) against $(2), counting build"; \
	  $(SANITIZER_RUN) $(BUILD)/$(1)$(COUNT_VARIANT)/test_lab$(3) $$(CRITERION_ARGS_2) \
	    || rc=1; \
	  $$(if $$(CRITERION_JSON),cat $$(CRITERION_JSON).part >> $$(CRITERION_JSON) 2>/dev/null; \
	    rm -f $$(CRITERION_JSON).part;) \
	fi; exit $$$$rc

$(BUILD)/$(1)$(VARIANT)/test_unit: $(BUILD)/$(1)$(VARIANT)/flags.txt $(TEST_SRC) $(TEST_HDR) \
		$$(wildcard $(2)/*.c $(2)/*.h) $$(COMMON_SRC) $$(COMMON_HDR)
	@$$(call require_stage,$(2),$(3))
	$$(CC) $$(BASE_CFLAGS) $$(VARIANT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS) \
		-Itests -I$(2) -Icommon -o $$@.tmp $(TEST_SRC) $$(wildcard $(2)/*.c) \
		$$(COMMON_SRC) -lcriterion $$(LIBS)
	@mv $$@.tmp $$@

$(BUILD)/$(1)$(COUNT_VARIANT)/test_flags.txt: FORCE
	@mkdir -p $$(@D)
	@echo '$$(CC) $$(BASE_CFLAGS) $$(COUNT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS)' \
		| cmp -s - $$@ || echo '$$(CC) $$(BASE_CFLAGS) $$(COUNT_CFLAGS) \
		$$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS)' > $$@

$(BUILD)/$(1)$(COUNT_VARIANT)/test_lab$(3): $(BUILD)/$(1)$(COUNT_VARIANT)/test_flags.txt \
		$$(wildcard tests/lab$(3)/*.c tests/lab$(3)/*.h) $(TEST_HDR) \
		$$(wildcard $(2)/*.c $(2)/*.h) $$(COMMON_SRC) $$(COMMON_HDR)
	@$$(call require_stage,$(2),$(3))
	$$(CC) $$(BASE_CFLAGS) $$(COUNT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS) \
		$$(TEST_INCLUDES_$(3)) -I$(2) -Icommon -o $$@.tmp \
		$$(wildcard tests/lab$(3)/*.c) $$(wildcard $(2)/*.c) $$(COMMON_SRC) \
		-lcriterion $$(LIBS)
	@mv $$@.tmp $$@
endef

$(foreach n,$(STAGES),$(eval $(call unit_rules,solution$(n),solutions/lab$(n),$(n))))
$(foreach n,$(STAGES),$(eval $(call unit_rules,lab$(n),labs/lab$(n),$(n))))

# ---- Python environment ----

.PHONY: deps venv
deps:
	@PYTHON=$(PYTHON) VENV=$(VENV) bash scripts/install-deps.sh

venv: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	@PYTHON=$(PYTHON) VENV=$(VENV) bash scripts/install-deps.sh --venv

# ---- make test ----

# Lab 1's starter leaves the distance functions TODO, so the distance tests must fail
# on it while the rest (the loader) passes; this checks exactly that.
LAB1_TAP := $(BUILD)/lab1$(VARIANT)/distance.tap
.PHONY: expect-fail-lab1
expect-fail-lab1: $(BUILD)/lab1$(VARIANT)/test_unit
	@b=$(BUILD)/lab1$(VARIANT)/test_unit; \
	$$b --filter='loader/*' >/dev/null 2>&1 || { \
	  echo "labs/lab1: the loader tests fail on the starter; run $$b --filter='loader/*'"; \
	  exit 1; }; \
	if $$b --filter='distance/*' --tap=$(LAB1_TAP) >/dev/null 2>&1; then \
	  echo "labs/lab1: every distance test passes on the starter, but its distance" \
	    "functions should be TODO (see $(LAB1_TAP))"; exit 1; fi; \
	failed=$$(sed -n 's/^not ok.* distance::\([a-z_]*\).*/\1/p' $(LAB1_TAP) | sort); \
	passed=$$(grep -v SKIP $(LAB1_TAP) | sed -n 's/^ok.* distance::\([a-z_]*\).*/\1/p' | sort); \
	[ -n "$$failed" ] || { echo "labs/lab1: the distance tests did not run properly" \
	  "(see $(LAB1_TAP))"; exit 1; }; \
	echo "labs/lab1 (starter, expected failure): the loader tests pass; the distance" \
	  "tests fail, as they must while sd_* are TODO:" $$failed; \
	[ -z "$$passed" ] || echo "labs/lab1: distance tests that already pass:" $$passed

.PHONY: test
test: deps
	@$(if $(NOT_RUN),echo "test: $(SKIP_NOTE)")
	$(MAKE) --no-print-directory $(foreach n,$(RUN_SOLUTIONS),solution$(n)) \
		$(foreach n,$(RUN_LABS),lab$(n))
	@set -e; for t in $(foreach n,$(RUN_SOLUTIONS),unit-solution$(n)); do \
	  $(MAKE) --no-print-directory $$t; done
	@# a starter lacks its lab's lesson, so tests/labN (which measure it) are left out
	@set -e; for t in $(foreach n,$(filter-out 1,$(RUN_LABS)),unit-lab$(n)) \
		$(if $(filter 1,$(RUN_LABS)),expect-fail-lab1); do \
	  $(MAKE) --no-print-directory $$t LAB_TESTS=no; done
	$(MAKE) --no-print-directory fuzz-replay
	$(MAKE) --no-print-directory check
	$(MAKE) --no-print-directory valgrind
	BUILD=$(BUILD) $(VENV)/bin/python -m pytest -rs $(PYTEST_ARGS)

# ---- make check: sanitizers ----

# A small scene for the sanitizer and valgrind runs: the paper's scene0 when it is there.
CHECK_SCENE := $(firstword $(wildcard ../shared/paper-scenes/scene0.json) scenes/mixed_10.json)
# A bad scene that fails late, at objects[9].kind, after the loader has allocated.
BAD_SCENE := $(BUILD)/check/bad-kind.json
$(BAD_SCENE): scenes/mixed_10.json
	@mkdir -p $(@D)
	sed 's/"octahedron"/"cylinder"/' $< > $@
# A sanitizer report exits with 86, so that it cannot pass for the renderer's own 1 or 2.
SANITIZER_ENV := ASAN_OPTIONS=exitcode=86:detect_leaks=1:abort_on_error=0 \
	LSAN_OPTIONS=exitcode=86 UBSAN_OPTIONS=exitcode=86:halt_on_error=1:print_stacktrace=1

# expect_status(STATUS, COMMAND...): runs the command, fails unless it exits with STATUS
expect_status = { s=0; $(2) 2>$(BUILD)/check/stderr.txt || s=$$?; \
	if [ $$s -ne $(1) ]; then cat $(BUILD)/check/stderr.txt; \
	  echo "check: exit status $$s, expected $(1): $(2)"; exit 1; fi; }

.PHONY: check
ifeq ($(DEBUG),1)
check: $(BAD_SCENE)
	@$(if $(NOT_RUN),echo "check: $(SKIP_NOTE)")
	$(MAKE) --no-print-directory $(foreach n,$(RUN_SOLUTIONS),solution$(n))
	@set -e; for n in $(RUN_SOLUTIONS); do \
	  $(SANITIZER_ENV) $(MAKE) --no-print-directory unit-solution$$n; done
	@set -e; \
	for n in $(RUN_SOLUTIONS); do \
	  r="$(SANITIZER_RUN) $(BUILD)/solution$$n$(VARIANT)/render"; \
	  out=$(BUILD)/check/solution$$n; \
	  export $(SANITIZER_ENV); \
	  $(call expect_status,0,$$r $(CHECK_SCENE) -W 64 -H 36 -o $$out.ppm >/dev/null); \
	  $(call expect_status,0,$$r $(CHECK_SCENE) -W 67 -H 37 --threads 3 >/dev/null); \
	  for aov in shaded depth normal id steps; do \
	    $(call expect_status,0,$$r $(CHECK_SCENE) -W 64 -H 36 --aov $$aov \
	      -o $$out-$$aov.pfm >/dev/null); done; \
	  $(call expect_status,1,$$r $(BUILD)/check/missing.json -W 8 -H 8); \
	  $(call expect_status,1,$$r $(BAD_SCENE)); \
	  $(call expect_status,1,$$r $(CHECK_SCENE) -W 8 -H 8 -o $(BUILD)/check/no/dir.ppm); \
	  $(call expect_status,2,$$r $(CHECK_SCENE) -W 12abc); \
	  echo "check: solution$$n: renders of $(CHECK_SCENE) and 4 bad runs are clean"; \
	done
	@$(MAKE) --no-print-directory check-threads DEBUG=
else
check:
	@$(MAKE) --no-print-directory check DEBUG=1
endif

# ---- make check-threads: ThreadSanitizer on the threaded stages ----

# Built with clang and its OpenMP runtime, whose Archer tool tells ThreadSanitizer about
# OpenMP's own barriers and locks (GCC's libgomp cannot: each of them would read as a race).
# The runtime itself is not instrumented, hence ignore_noninstrumented_modules. A report
# exits with 86, as in make check.
TSAN_CC ?= clang
TSAN_BUILD := $(BUILD)/tsan
threaded = $(foreach n,$(1),$(if $(findstring -fopenmp,$(STAGE_CFLAGS_$(n))),$(n)))
THREADED_STAGES := $(call threaded,$(RUN_SOLUTIONS))
TSAN_ENV := TSAN_OPTIONS=ignore_noninstrumented_modules=1:halt_on_error=1:exitcode=86
TSAN_SCENES := $(CHECK_SCENE) scenes/mixed_50.json

# TSAN_TARGETS: the builds to check (a student's: make check-threads TSAN_TARGETS=lab8);
# by default the threaded solutions, or in a handout, which has none, the threaded labs.
THREADED_LABS := $(call threaded,$(RUN_LABS))
TSAN_TARGETS ?= $(or $(foreach n,$(THREADED_STAGES),solution$(n)),\
	$(foreach n,$(THREADED_LABS),lab$(n)))

.PHONY: check-threads
ifeq ($(strip $(TSAN_TARGETS)),)
# none to run: a CPU without AVX2 skips them, as make check does; none at all is an error
check-threads:
	@$(if $(strip $(call threaded,$(SOLUTION_STAGES) $(LAB_STAGES))),\
	  echo "check-threads: $(SKIP_NOTE)",echo "check-threads: no threaded stage here"; exit 1)
else
check-threads:
	@mkdir -p $(BUILD)/check
	$(MAKE) --no-print-directory $(TSAN_TARGETS) \
		CC=$(TSAN_CC) OPT='-O1 -g -fsanitize=thread' BUILD=$(TSAN_BUILD) DEBUG= COUNT= \
		PRECISION=
	@set -e; export $(TSAN_ENV); \
	for name in $(TSAN_TARGETS); do r=$(TSAN_BUILD)/$$name/render; \
	  for scene in $(TSAN_SCENES); do for t in 2 3 8; do \
	    $(call expect_status,0,$(NO_ASLR) $$r $$scene -W 67 -H 37 --threads $$t \
	      -o $(BUILD)/check/tsan.ppm >/dev/null); done; done; \
	  echo "check-threads: $$name: ThreadSanitizer finds no race on 2, 3 and 8" \
	    "threads ($(TSAN_SCENES))"; done
endif

# ---- make valgrind ----

VALGRIND := valgrind -q --leak-check=full --errors-for-leak-kinds=definite,indirect,possible \
	--suppressions=tests/valgrind.supp

# The last stage this machine can run, which is the one most unlike stage 1.
VALGRIND_LAST := $(BUILD)/solution$(lastword $(RUN_SOLUTIONS))$(VARIANT)/render

.PHONY: valgrind
valgrind: $(BUILD)/solution1$(VARIANT)/render $(VALGRIND_LAST) $(BAD_SCENE)
	$(if $(findstring -debug,$(VARIANT)),$(error valgrind: use a build without DEBUG=1))
	$(VALGRIND) --error-exitcode=1 $< $(CHECK_SCENE) -W 32 -H 18 -o $(BUILD)/check/vg.ppm
	$(VALGRIND) --error-exitcode=1 $(VALGRIND_LAST) $(CHECK_SCENE) -W 37 -H 21 \
		-o $(BUILD)/check/vg-last.ppm
	@# the bad runs exit 1 or 2 themselves: valgrind's own errors exit 99 here
	@for args in "$(BAD_SCENE)" "$(BUILD)/check/missing.json" \
		"$(CHECK_SCENE) -W 8 -H 8 -o $(BUILD)/check/no/dir.ppm" "$(CHECK_SCENE) -W 0"; do \
	  $(VALGRIND) --error-exitcode=99 $< $$args 2>$(BUILD)/check/vg-stderr.txt; s=$$?; \
	  if [ $$s -ne 1 ] && [ $$s -ne 2 ]; then cat $(BUILD)/check/vg-stderr.txt; \
	    echo "valgrind: exit status $$s on: render $$args"; exit 1; fi; \
	  echo "valgrind: clean on a bad run (exit $$s): render $$args"; done
