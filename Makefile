# Sphere-tracing performance lab. `make help` lists the targets.
#
#   make solutionN        build/solutionN/render from solutions/labN (reference stage N)
#   make labN             build/labN/render from labs/labN (your copy of lab N)
#   make grade [LAB=N]    grade a lab (the one built last by default)
#   make test             install what is missing, build everything, run all tests
#
# Variants: COUNT=1 (flop-counting build, build/<name>-count), DEBUG=1 (sanitizers,
# build/<name>-debug), PRECISION=double (build/<name>-double). CC=clang works too.

# The ladder: stage N's solution lives in solutions/labN, its lab starter in labs/labN.
# A new stage is a new folder plus its number here.
STAGES := 1 2 3 4 5 6 7 8

CC ?= cc
BUILD ?= build
PYTHON ?= python3
VENV ?= .venv
OPT ?= -O3
EXTRA_CFLAGS ?=

WARN := -Wall -Wextra -Wshadow -Wvla -Wstrict-prototypes
CJSON_CFLAGS := $(shell pkg-config --cflags libcjson 2>/dev/null || echo -I/usr/include/cjson)
CJSON_LIBS := $(shell pkg-config --libs libcjson 2>/dev/null || echo -lcjson)
BASE_CFLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L $(WARN) $(CJSON_CFLAGS)
LIBS := $(CJSON_LIBS) -lm

# What a build needs beyond make: a C compiler and cJSON's header, and Criterion's for the
# unit tests and the grader. A goal that builds stops at once with one line when one is
# missing, naming `make deps`, which installs them with apt-get (`make test` and `make
# demo` run it first, so they are not checked here).
SETS_UP := test deps venv demo help clean scenes grader-test slides-test slides-clean quote-figures
NEEDS_BUILD := $(filter-out $(SETS_UP),$(or $(MAKECMDGOALS),all))
NEEDS_TESTS := $(filter unit-% grade batch gradescope check expect-fail-lab1,$(NEEDS_BUILD))
# has_header(HEADER): "ok" when the compiler finds HEADER with this build's flags
has_header = $(shell printf '\043include <$(1)>\n' | $(CC) $(CJSON_CFLAGS) $(EXTRA_CFLAGS) \
	-E -x c - >/dev/null 2>&1 && echo ok)
ifneq ($(NEEDS_BUILD),)
ifeq ($(shell command -v $(firstword $(CC)) 2>/dev/null),)
$(error make $(NEEDS_BUILD): no C compiler '$(CC)': run 'make deps' (it installs build-essential))
endif
ifneq ($(call has_header,cjson/cJSON.h),ok)
$(error make $(NEEDS_BUILD): cjson/cJSON.h not found, libcjson-dev is missing: run 'make deps' \
	to install it)
endif
ifneq ($(NEEDS_TESTS),)
ifneq ($(call has_header,criterion/criterion.h),ok)
$(error make $(NEEDS_BUILD): criterion/criterion.h not found, libcriterion-dev is missing: run \
	'make deps' to install it)
endif
endif
endif

# Flags a stage's lesson adds (only the stage that teaches them may change them).
STAGE_CFLAGS_6 := -mavx2 -mfma
STAGE_CFLAGS_7 := -mavx2 -mfma
STAGE_CFLAGS_8 := -mavx2 -mfma -fopenmp

VARIANT :=
VARIANT_CFLAGS := $(OPT)
ifeq ($(COUNT),1)
VARIANT := $(VARIANT)-count
VARIANT_CFLAGS += -DCOUNT_FLOPS
endif
ifeq ($(DEBUG),1)
VARIANT := $(VARIANT)-debug
VARIANT_CFLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined \
	-fno-sanitize-recover=all $(filter -DCOUNT_FLOPS,$(VARIANT_CFLAGS))
endif
ifeq ($(PRECISION),double)
VARIANT := $(VARIANT)-double
VARIANT_CFLAGS += -DREAL_DOUBLE
endif

COMMON_SRC := $(filter-out common/main.c,$(wildcard common/*.c))
COMMON_HDR := $(wildcard common/*.h)

# The stages whose folders exist, and the solutions this machine can run (AVX2 for some).
SOLUTION_STAGES := $(foreach n,$(STAGES),$(if $(wildcard solutions/lab$(n)),$(n)))
LAB_STAGES := $(foreach n,$(STAGES),$(if $(wildcard labs/lab$(n)),$(n)))
CPU_HAS_AVX2 := $(shell grep -qw avx2 /proc/cpuinfo 2>/dev/null && echo yes)
# stage_runs(N): non-empty when this machine can run stage N
stage_runs = $(if $(findstring avx2,$(STAGE_CFLAGS_$(1))),$(CPU_HAS_AVX2),yes)
RUN_SOLUTIONS := $(foreach n,$(SOLUTION_STAGES),$(if $(call stage_runs,$(n)),$(n)))

.PHONY: all help solutions labs clean FORCE
all: solutions labs

# The Makefile's header, then each mk/*.mk's: every target a user runs, with its variables.
help:
	@for f in Makefile $(sort $(wildcard mk/*.mk)); do \
		sed -n '1,/^$$/p' $$f | sed 's/^# \{0,1\}//'; done

# stage_rules(NAME, SOURCE_DIR, STAGE_NUMBER): the targets of one build of one stage.
define stage_rules
.PHONY: $(1)
$(1): $(BUILD)/$(1)$(VARIANT)/render

$(BUILD)/$(1)$(VARIANT)/flags.txt: FORCE
	@mkdir -p $$(@D)
	@echo '$$(CC) $$(BASE_CFLAGS) $$(VARIANT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS)' \
		| cmp -s - $$@ || echo '$$(CC) $$(BASE_CFLAGS) $$(VARIANT_CFLAGS) \
		$$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS)' > $$@

$(BUILD)/$(1)$(VARIANT)/render: $(BUILD)/$(1)$(VARIANT)/flags.txt $$(wildcard $(2)/*.c \
		$(2)/*.h) $$(COMMON_SRC) $$(COMMON_HDR) common/main.c
	@$$(call require_stage,$(2),$(3))
	$$(CC) $$(BASE_CFLAGS) $$(VARIANT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS) \
		-DBUILD_NAME='"$(1)"' -I$(2) -Icommon -o $$@.tmp $$(wildcard $(2)/*.c) \
		$$(COMMON_SRC) common/main.c $$(LIBS)
	@mv $$@.tmp $$@
	@echo "built $$@"
endef

# A stage that needs AVX2 says so in one line on a CPU without it.
require_stage = test -d $(1) || { echo "$(1) does not exist yet"; exit 1; }; \
	if [ -n "$(findstring avx2,$(STAGE_CFLAGS_$(2)))" ]; then \
	  grep -qw avx2 /proc/cpuinfo 2>/dev/null || { \
	  echo "stage $(2) needs an x86-64 CPU with AVX2 and FMA; this machine has none"; \
	  exit 1; }; fi

$(foreach n,$(STAGES),$(eval $(call stage_rules,solution$(n),solutions/lab$(n),$(n))))
$(foreach n,$(STAGES),$(eval $(call stage_rules,lab$(n),labs/lab$(n),$(n))))

# `make grade` grades the lab built last: `make labN` records N, even when up to date.
$(foreach n,$(STAGES),$(eval lab$(n): ; @mkdir -p $(BUILD) && echo $(n) > $(BUILD)/last-lab))

solutions: $(addprefix solution,$(SOLUTION_STAGES))
labs: $(addprefix lab,$(LAB_STAGES))

clean:
	rm -rf $(BUILD)

FORCE:

-include mk/*.mk
