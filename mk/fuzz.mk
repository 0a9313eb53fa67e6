# mk/fuzz.mk: fuzzing what reads untrusted bytes. Included by the Makefile.
#
#   make fuzz [FUZZ_S=3600] [FUZZ_TARGETS='scene imageio extract']
#                        fuzzes each target in turn; FUZZ_S is the total time in seconds,
#                        shared equally by the targets (default 600); new crashers go to
#                        $(BUILD)/fuzz/crashes/TARGET/, the growing corpus to
#                        $(BUILD)/fuzz/corpus/TARGET/, the numbers to $(BUILD)/fuzz/summary.txt
#   make fuzz-replay     replays the committed regression corpus (fuzz/regressions/) and the
#                        seeds through the scene target on every stage (sanitizer builds, no
#                        libFuzzer); `make test` runs it. The Python targets' corpora are
#                        replayed by pytest (fuzz/tests/).
#
# The scene target is built with clang (-fsanitize=fuzzer,address,undefined) against one
# stage, FUZZ_STAGE (default 6: its scene_build does the most with the loader's values:
# bounds, object-space transforms, padded blocks of eight); every stage replays its corpus
# afterwards.

FUZZ_S ?= 600
FUZZ_TARGETS ?= scene imageio extract
FUZZ_STAGE ?= 6
FUZZ_CC ?= clang
FUZZ_DIR := $(BUILD)/fuzz
FUZZ_CFLAGS := -O1 -g -fno-omit-frame-pointer -fno-sanitize-recover=all
# The seeds of the scene target: every committed scene and the paper's, where they are.
FUZZ_SCENE_SEEDS := $(wildcard scenes/*.json scenes/stress/*.json ../shared/paper-scenes/*.json)
FUZZ_SCENE_REGRESSIONS := $(wildcard fuzz/regressions/scene/*)

# scene_fuzz_rules(STAGE): the libFuzzer build and the replay build against one stage
define scene_fuzz_rules
$(FUZZ_DIR)/scene_fuzz-stage$(1): fuzz/scene_fuzz.c $$(wildcard solutions/lab$(1)/*.c \
		solutions/lab$(1)/*.h) $$(COMMON_SRC) $$(COMMON_HDR)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $$(BASE_CFLAGS) $$(FUZZ_CFLAGS) -fsanitize=fuzzer,address,undefined \
		$$(STAGE_CFLAGS_$(1)) -Isolutions/lab$(1) -Icommon -o $$@.tmp fuzz/scene_fuzz.c \
		$$(wildcard solutions/lab$(1)/*.c) $$(COMMON_SRC) $$(LIBS)
	@mv $$@.tmp $$@

$(FUZZ_DIR)/scene_replay-stage$(1): fuzz/scene_fuzz.c fuzz/replay_main.c \
		$$(wildcard solutions/lab$(1)/*.c solutions/lab$(1)/*.h) $$(COMMON_SRC) $$(COMMON_HDR)
	@mkdir -p $$(@D)
	$$(CC) $$(BASE_CFLAGS) $$(FUZZ_CFLAGS) -fsanitize=address,undefined \
		$$(STAGE_CFLAGS_$(1)) -Isolutions/lab$(1) -Icommon -o $$@.tmp fuzz/scene_fuzz.c \
		fuzz/replay_main.c $$(wildcard solutions/lab$(1)/*.c) $$(COMMON_SRC) $$(LIBS)
	@mv $$@.tmp $$@
endef
$(foreach n,$(STAGES),$(eval $(call scene_fuzz_rules,$(n))))

# The loader's line coverage reached by the corpus (gcov; no sanitizers, -O0).
$(FUZZ_DIR)/scene_gcov-stage$(FUZZ_STAGE): fuzz/scene_fuzz.c fuzz/replay_main.c \
		$(wildcard solutions/lab$(FUZZ_STAGE)/*.c solutions/lab$(FUZZ_STAGE)/*.h) \
		$(COMMON_SRC) $(COMMON_HDR)
	@mkdir -p $(@D)
	$(CC) $(BASE_CFLAGS) -O0 --coverage $(STAGE_CFLAGS_$(FUZZ_STAGE)) \
		-Isolutions/lab$(FUZZ_STAGE) -Icommon -o $@ fuzz/scene_fuzz.c fuzz/replay_main.c \
		$(wildcard solutions/lab$(FUZZ_STAGE)/*.c) $(COMMON_SRC) $(LIBS)

FUZZ_REPLAYS := $(foreach n,$(RUN_SOLUTIONS),$(FUZZ_DIR)/scene_replay-stage$(n))

.PHONY: fuzz fuzz-replay fuzz-build
fuzz-build: $(FUZZ_DIR)/scene_fuzz-stage$(FUZZ_STAGE) $(FUZZ_DIR)/scene_gcov-stage$(FUZZ_STAGE) \
		$(FUZZ_REPLAYS)

# NO_ASLR (mk/test.mk): the sanitizer runtimes need it on some kernels; children keep it.
fuzz: deps fuzz-build
	$(NO_ASLR) $(VENV)/bin/python fuzz/run.py --seconds $(FUZZ_S) --build $(BUILD) \
		--stage $(FUZZ_STAGE) $(FUZZ_TARGETS)

# The replay runs with the sanitizers' reports fatal, as `make check` does.
fuzz-replay: $(FUZZ_REPLAYS)
	@set -e; for r in $(FUZZ_REPLAYS); do \
	  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	    $(NO_ASLR) $$r $(FUZZ_SCENE_REGRESSIONS) $(FUZZ_SCENE_SEEDS); done
