# mk/grade.mk: the grader. Included by the Makefile, whose variables it uses.
#
#   make grade [LAB=N]                          grade labs/labN (default: the lab built last)
#   make batch LAB=N SUBMISSIONS=DIR OUT=DIR    grade every submission in DIR (resumable)
#   make gradescope LAB=N                       build/gradescope/labN.zip
#   make handout LAB=N                          build/handout/labN.tar.gz
#   make grader-test                            the grader's own tests (pytest)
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
	@$(GRADER_PY) -m grader batch --lab $(LAB) $(GRADE_ARGS) "$(SUBMISSIONS)" "$(OUT)"

gradescope: venv
	$(call need_lab,make gradescope)
	@$(GRADER_PY) -m grader gradescope --lab $(LAB)

handout: venv
	$(call need_lab,make handout)
	@$(GRADER_PY) -m grader handout --lab $(LAB)

grader-test: venv
	$(GRADER_PY) -m pytest grader/tests $(PYTEST_ARGS)
