# mk/slides.mk: the lecture slides. Included by the Makefile, whose variables it uses.
#
#   make slides          build/slides/*.html: each lab's deck in two versions, the lecture
#                        (labN-lecture.html, before the lab: no solution code) and the
#                        review (labN-review.html, after the deadline), and the deck on the
#                        method (index.html lists them); installs Marp with npm ci when needed
#   make slides-check    opens every deck in headless Chromium (installed with apt-get when
#                        missing), checks each slide, screenshots into build/slides/shots/
#   make slides-test     the tests of the slide generator (pytest; no node, no browser)
#   make slides-clean    removes build/slides
#
# Variables: SLIDES_TABLE (the measured table the numbers come from; default the one the
# READMEs quote, docs/measured/QUOTED), SLIDES_SCENE and SLIDES_PICTURE (the pictures' scene
# and size), SLIDES_SHOTS (screenshots per deck, 0 for every slide), CHROMIUM (the browser).

SLIDES_OUT := $(BUILD)/slides
SLIDES_TABLE ?=
SLIDES_SCENE ?= scenes/mixed_50.json
SLIDES_PICTURE ?= 480x270
SLIDES_SHOTS ?= 3
CHROMIUM ?= chromium

SLIDES_PY = $(VENV)/bin/python
SLIDES_NPM_STAMP := slides/node_modules/.npm-ci
SLIDES_MARP := slides/node_modules/.bin/marp
# the decks deck.py writes, one or two per source (build/slides/md/*.md), once it has run
slides_decks = $(basename $(notdir $(wildcard $(SLIDES_OUT)/md/*.md)))

# The stages with a solution, and those this machine can run (stage 6 needs AVX2).
SLIDES_STAGES := $(SOLUTION_STAGES)
SLIDES_RUN := $(RUN_SOLUTIONS)

# slides_need(COMMAND, PACKAGES): apt-get install PACKAGES (as root or through sudo) when
# COMMAND is not on the PATH.
slides_need = command -v $(1) >/dev/null 2>&1 || { \
	echo "slides: $(1) is missing; installing $(2) with apt-get"; \
	if [ "$$(id -u)" -eq 0 ]; then su=; elif command -v sudo >/dev/null 2>&1; then su=sudo; \
	else echo "slides: run as root or install sudo to apt-get install $(2)"; exit 1; fi; \
	$$su apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$su apt-get install -y -qq \
	  --no-install-recommends $(2) >/dev/null || exit 1; \
	command -v $(1) >/dev/null 2>&1 || { echo "slides: still no $(1) after installing $(2)"; \
	  exit 1; }; }

.PHONY: slides slides-install slides-renderers slides-check slides-test slides-clean

# Marp CLI at the version pinned in slides/package-lock.json, again only when it changed.
# puppeteer-core downloads no browser: the HTML needs none, slides-check uses Debian's.
$(SLIDES_NPM_STAMP): slides/package.json slides/package-lock.json
	@$(call slides_need,npm,nodejs npm)
	cd slides && PUPPETEER_SKIP_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error
	@touch $@

slides-install: $(SLIDES_NPM_STAMP)

# The build of every stage this machine can run, for the pictures.
slides-renderers:
	@$(if $(filter-out $(SLIDES_RUN),$(SLIDES_STAGES)),echo "slides: stages \
	$(filter-out $(SLIDES_RUN),$(SLIDES_STAGES)) need AVX2 and FMA: not rendered here")
	@set -e; for n in $(SLIDES_RUN); do \
	  $(MAKE) --no-print-directory solution$$n COUNT=0 DEBUG=0 PRECISION=float \
	    BUILD=$(BUILD) >/dev/null; done

slides: $(SLIDES_NPM_STAMP) venv slides-renderers
	@$(SLIDES_PY) slides/measure.py --out $(SLIDES_OUT) --build $(BUILD) \
		--stages "$(SLIDES_RUN)" --all-stages "$(SLIDES_STAGES)" --scene $(SLIDES_SCENE) \
		--picture-size $(SLIDES_PICTURE) $(if $(SLIDES_TABLE),--table $(SLIDES_TABLE))
	@$(SLIDES_PY) slides/deck.py --out $(SLIDES_OUT)/md \
		--metrics $(SLIDES_OUT)/data/metrics.json --index $(SLIDES_OUT)/index.html
	@# the list of decks is the shell's: make expands a recipe before deck.py writes them
	@stale=; decks=; for m in $(SLIDES_OUT)/md/*.md; do \
	  d=$$(basename $$m .md); h=$(SLIDES_OUT)/$$d.html; decks="$$decks $$h"; \
	  for dep in $$m slides/theme/lab.css slides/marp.config.mjs; do \
	    [ $$h -nt $$dep ] || stale=yes; done; done; \
	for h in $(SLIDES_OUT)/*.html; do case " $$decks $(SLIDES_OUT)/index.html " in \
	  *" $$h "*) ;; *) rm -f $$h;; esac; done; \
	if [ -n "$$stale" ]; then \
	  $(SLIDES_MARP) --no-stdin -c slides/marp.config.mjs --theme-set slides/theme/lab.css \
	    --input-dir $(SLIDES_OUT)/md -o $(SLIDES_OUT) >$(SLIDES_OUT)/marp.log 2>&1 \
	    || { cat $(SLIDES_OUT)/marp.log; exit 1; }; rm -f $(SLIDES_OUT)/marp.log; fi; \
	echo "slides:$$decks (index: $(SLIDES_OUT)/index.html)"

slides-check: slides
	@$(call slides_need,$(CHROMIUM),chromium)
	@rm -rf $(SLIDES_OUT)/shots
	@node slides/check.mjs --out $(SLIDES_OUT)/shots --shots $(SLIDES_SHOTS) \
		--chromium "$$(command -v $(CHROMIUM))" \
		$(foreach d,$(slides_decks),$(SLIDES_OUT)/$(d).html)
	@$(SLIDES_PY) slides/shots.py $(SLIDES_OUT)/shots/*.png

slides-test: venv
	$(SLIDES_PY) -m pytest -q slides/tests $(PYTEST_ARGS)

slides-clean:
	rm -rf $(SLIDES_OUT)
