# mk/bench.mk: the benchmarks, the run-time-against-error study, the stress suite, the demo.
#
#   make bench [QUICK=1] [WIDTH= HEIGHT=]   time, count, check every stage; knob sweep;
#                          stage 8 on 1 to N threads and its tiles' costs (bench/threads.py)
#   make bench-ladder [PUBLISHED=path/to/main [PUBLISHED_IMPLS="ref vec4"]]
#                          every stage on mixed 371 (960x540) and all.json (1920x1080),
#                          and a published build timed in the same rounds
#   make demo [SCENE= WIDTH= HEIGHT=]   every stage on one scene, live table (build/demo/)
#   make stress            the whole stress suite and the compiler matrix
#   make scenes            generate the sweep scenes into build/scenes/
#   make measured [ROUNDS=N QUICK=1]   this machine's measured table (docs/measured/), the
#                          figures the READMEs and slides quote; STAGE=N: only stage N's,
#                          added to the quoted table
#   make quote-figures [MEASURED=docs/measured/NAME.json]   the READMEs' figures from it
#
# Every target runs over the stages that exist (STAGES with a solutions/labN folder).

BENCH_STAGES = $(SOLUTION_STAGES)
BENCH_PY = $(VENV)/bin/python
BENCH_QUICK = $(if $(filter 1 yes true,$(QUICK)),--quick)
BENCH_ARGS = --stages "$(BENCH_STAGES)"
BENCH_SIZE = $(if $(WIDTH),--width $(WIDTH)) $(if $(HEIGHT),--height $(HEIGHT))

# `venv` (the Python environment from requirements.txt) and `deps` (also the C toolchain
# and libraries) come from mk/test.mk.
.PHONY: bench bench-ladder demo stress scenes measured quote-figures

bench: venv
	$(BENCH_PY) -m bench.run_bench $(BENCH_QUICK) $(BENCH_ARGS) $(BENCH_SIZE)
	$(BENCH_PY) -m bench.error_study $(BENCH_QUICK) $(BENCH_ARGS)
	$(if $(filter 8,$(BENCH_STAGES)),$(BENCH_PY) -m bench.threads $(BENCH_QUICK))

bench-ladder: venv
	$(BENCH_PY) -m bench.ladder $(BENCH_ARGS) $(if $(PUBLISHED),--published "$(PUBLISHED)") \
		$(if $(PUBLISHED_IMPLS),--published-impls "$(PUBLISHED_IMPLS)")

demo: deps
	$(BENCH_PY) -m bench.demo $(BENCH_ARGS) $(if $(SCENE),--scene "$(SCENE)") $(BENCH_SIZE)

stress: venv
	STRESS_HEAVY=1 BENCH_STAGES="$(BENCH_STAGES)" $(BENCH_PY) -m pytest -q \
		-p no:cacheprovider bench/tests/test_stress.py
	$(BENCH_PY) -m bench.matrix $(BENCH_ARGS)

scenes: venv
	$(BENCH_PY) scenes/generate.py sweep --out-dir build/scenes

measured: venv
	$(BENCH_PY) -m bench.measured $(if $(ROUNDS),--rounds $(ROUNDS)) \
		$(if $(STAGE),--stage $(STAGE)) $(BENCH_QUICK)

quote-figures: venv
	$(BENCH_PY) -m bench.quotes $(if $(MEASURED),--table $(MEASURED))
