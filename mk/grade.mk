# mk/grade.mk: the grader. Included by the Makefile, whose variables it uses.
#
#   make grade [LAB=N]                          grade labs/labN (default: the lab built last)
#   make batch LAB=N SUBMISSIONS=DIR OUT=DIR    grade every submission in DIR (resumable)
#              [JOBS=N]                         N at a time (default: the CPUs less one)
#   make gradescope LAB=N                       build/gradescope/labN.zip
#   make handout LAB=N                          build/handout/labN.tar.gz
#   make grader-test                            the grader's own tests (pytest)
#   make preprocess-labN                        what the compiler sees of labs/labN (below)
#
# GRADE_ARGS goes to the grader (python -m grader --help lists the options). Each target
# makes the Python environment first when it is missing (`make venv`); the C toolchain and
# libraries are checked by the Makefile, which names `make deps` when one is missing.

GRADE_ARGS ?=
GRADER_PY = $(VENV)/bin/python
grade_lab = $(if $(LAB),--lab $(LAB))
need_lab = $(if $(LAB),,$(error $(1) needs LAB=N))

.PHONY: grade batch gradescope handout grader-test

grade: venv
	@$(GRADER_PY) -m grader grade $(grade_lab) $(GRADE_ARGS)

batch: venv
	$(call need_lab,make batch)
	$(if $(and $(SUBMISSIONS),$(OUT)),,$(error make batch needs SUBMISSIONS=DIR OUT=DIR))
	@$(GRADER_PY) -m grader batch --lab $(LAB) $(if $(JOBS),--jobs "$(JOBS)") $(GRADE_ARGS) \
		"$(SUBMISSIONS)" "$(OUT)"

gradescope: venv
	$(call need_lab,make gradescope)
	@$(GRADER_PY) -m grader gradescope --lab $(LAB)

handout: venv
	$(call need_lab,make handout)
	@$(GRADER_PY) -m grader handout --lab $(LAB)

grader-test: venv
	$(GRADER_PY) -m pytest grader/tests $(PYTEST_ARGS)

# preprocess-NAME: every file of NAME's folder preprocessed (-E -dD, with line markers) with
# the flags and include order of the two builds that compile it: the renderer's, into
# $(BUILD)/preprocess/NAME.i, and the counting build of the lab tests, into
# $(BUILD)/preprocess/NAME-count.i. The grader's static check reads these, so that no macro,
# token paste or _Pragma hides what the compiler sees.
# preprocess_rules(NAME, SOURCE_DIR, STAGE_NUMBER)
define preprocess_rules
.PHONY: preprocess-$(1)
preprocess-$(1):
	@$$(call require_stage,$(2),$(3))
	@mkdir -p $(BUILD)/preprocess
	$$(CC) -E -dD $$(BASE_CFLAGS) $$(VARIANT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS) \
		-DBUILD_NAME='"$(1)"' -I$(2) -Icommon $$(wildcard $(2)/*.c $(2)/*.h) \
		> $(BUILD)/preprocess/$(1).i
	$$(CC) -E -dD $$(BASE_CFLAGS) $$(COUNT_CFLAGS) $$(STAGE_CFLAGS_$(3)) $$(EXTRA_CFLAGS) \
		$$(TEST_INCLUDES_$(3)) -I$(2) -Icommon $$(wildcard $(2)/*.c $(2)/*.h) \
		> $(BUILD)/preprocess/$(1)-count.i
endef

$(foreach n,$(STAGES),$(eval $(call preprocess_rules,lab$(n),labs/lab$(n),$(n))))
