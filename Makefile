# rollpack: the 2-D DEM study of rolling friction in granular packing, on rollpack's native
# engine (the default) or Debian's YADE (ENGINE=yade).
# Every target depends on `setup` (the analysis packages and the native engine), and those that
# run YADE on `setup-yade` too, so any of them works as the very first command on a fresh
# Debian 12 machine; a native run never needs YADE installed.

PY      := /usr/bin/python3
DEBS    := python3-numpy python3-scipy python3-pandas python3-matplotlib g++ python3-dev pybind11-dev
YADE_DEBS := yade python3-yade
TEST_DEBS := python3-pytest python3-pytest-xdist python3-vtk9 python3-sphinx python3-myst-parser lammps
# the manual (make docs): Sphinx with Markdown pages; numpy, because its parameter reference imports the package
DOCS_DEBS := python3-sphinx python3-myst-parser python3-numpy
# the small default packing of `make run`
B       ?= 0.05
MU      ?= 0.36
N       ?= 1000
SEED    ?= 1
OUT     ?= runs/small
DT      ?= 1e-6
ENGINE  ?= native
TABLE   ?= params/smoke.table
SWEEP   ?= runs/$(basename $(notdir $(TABLE)))
JOBS    ?= $(shell nproc)
# pytest-xdist workers of `make test` (tests/conftest.py keeps each test file on one worker)
TEST_JOBS ?= 2

.PHONY: setup setup-yade test run pack analyze sweep sweep-slurm paper seeds methods biaxial biaxial-damping repose repose-damping
.PHONY: repose-d0.2 size plateau choices demo figures frictionless validation validation-engines validation-methods
.PHONY: validation-scenarios validation-repose bench bench-quick clean help

help:
	@echo "make setup | setup-yade | test | run | pack B= MU= N= SEED= OUT= | sweep TABLE= | paper | seeds | methods | biaxial | biaxial-damping | repose | repose-damping | repose-d0.2 | size | plateau | choices | demo | figures | frictionless | validation | validation-engines | validation-methods | validation-scenarios | validation-repose | bench | bench-quick | docs"

# install whichever of the Debian packages $(1) are missing, with apt-get as root or through sudo
define apt_install
	@missing=""; for p in $(1); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "rollpack: installing from Debian:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null \
	  || { echo "rollpack: could not install$$missing (need root or sudo)"; exit 1; }; \
	fi
endef

setup:
	$(call apt_install,$(DEBS))
	@$(PY) -c "import numpy, scipy, pandas, matplotlib" \
	  || { echo "rollpack: $(PY) cannot import the analysis packages"; exit 1; }
	@$(MAKE) --no-print-directory native

# Debian's YADE, for ENGINE=yade, a table with yade rows, the benchmarks and the tests
setup-yade: setup
	$(call apt_install,$(YADE_DEBS))

# what a target adds to `setup` when it runs YADE: ENGINE=yade, or (a sweep) a table naming it
YADE_SETUP  = $(if $(filter yade,$(ENGINE)),setup-yade)
TABLE_SETUP = $(if $(or $(filter yade,$(ENGINE)),$(shell grep -qsE "[\"']yade[\"']" $(TABLE) && echo yade)),setup-yade)

# the native engine: one shared module, rebuilt when its sources change. No -march=native and
# no -ffast-math, and no contraction into multiply-adds: a checkpoint must resume identically on
# any node, and the arithmetic must stay YADE's (docs/manual/engines/yade-step.md).
NATIVE_SRC := native/engine.cpp native/bindings.cpp native/engine.hpp native/kernels.hpp
NATIVE_SO  := native/build/rollpack_native$(shell $(PY)-config --extension-suffix 2>/dev/null || echo .so)
NATIVE_VERSION = 1.0+$(shell { cat $(NATIVE_SRC); echo '$(CXXFLAGS_NATIVE)'; } | sha1sum | cut -c1-12)
CXXFLAGS_NATIVE := -O3 -fno-math-errno -std=c++17 -fPIC -shared -fopenmp -ffp-contract=off -fno-fast-math -Wall

.PHONY: native
native: $(NATIVE_SO)

$(NATIVE_SO): $(NATIVE_SRC) Makefile
	@mkdir -p native/build
	@echo "rollpack: building the native engine ($@)"
	g++ $(CXXFLAGS_NATIVE) -DROLLPACK_NATIVE_VERSION='"$(NATIVE_VERSION)"' $$($(PY)-config --includes) \
	  native/engine.cpp native/bindings.cpp -o $@.tmp && mv $@.tmp $@

test: setup-yade
	$(call apt_install,$(TEST_DEBS))
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup

# the manual, docs/manual/ -> docs/manual/_build/html/ (Sphinx, Markdown pages through MyST); every
# warning is an error, as in make test (tests/test_docs.py), so a broken page or figure fails here
.PHONY: docs
docs:
	$(call apt_install,$(DOCS_DEBS))
	$(PY) -m sphinx -W --keep-going -b html docs/manual docs/manual/_build/html
	@echo "rollpack: the manual is docs/manual/_build/html/index.html"

run: setup $(YADE_SETUP)
	$(MAKE) --no-print-directory pack B=$(B) MU=$(MU) N=$(N) SEED=$(SEED) OUT=$(OUT) DT=$(DT) ENGINE=$(ENGINE)
	$(PY) -m postproc analyze $(OUT)
	@echo "rollpack: results in $(OUT)/ (summary.json, analysis.json, figures/)"

pack: setup $(YADE_SETUP)
	$(PY) scripts/pack.py engine=$(ENGINE) b=$(B) mu=$(MU) n=$(N) seed=$(SEED) dt=$(DT) out=$(OUT)

analyze: setup
	$(PY) -m postproc analyze $(OUT)

# a yade-batch table as a sweep (JOBS rows at a time, each a scripts/pack.py; rows of a table
# without an engine column run on ENGINE): finished rows are skipped, interrupted ones resume
sweep: setup $(TABLE_SETUP)
	$(PY) scripts/sweep.py $(TABLE) $(SWEEP) --jobs $(JOBS) --engine $(ENGINE)

# the same table on SLURM: one array task per row, then an aggregation job after the array
PARTITION ?=
TIME      ?= 24:00:00
MEM       ?= 2G
sweep-slurm: setup $(TABLE_SETUP)
	$(PY) scripts/slurm_sweep.py $(TABLE) $(SWEEP) --engine $(ENGINE) $(if $(PARTITION),--partition $(PARTITION)) --time $(TIME) --mem $(MEM)

# The study's sweeps: run a table into runs/<name>/ (interrupted, it resumes where it stopped: run
# it again), then publish its small outputs (each run's summary.json and analysis.json, the
# aggregated tables, comparison.md, figures) in results/<name>/ (results/<name>/<engine>/ for an
# engine other than native), the sweep's status kept. Each such target writes that one folder, whose
# README.md names the target. Publishing works on a sweep in progress too, and rows published there
# already are not run again (a fresh checkout resumes from what was committed). A folder below
# another one that holds its own summary.csv (a variant, another engine) is a study of its own: the
# outer one's tables leave it out. $(3): more options of postproc publish; $(4): the folder, when
# it is not `results_of` $(2) (a table whose rows name their engine publishes in one folder).
results_of = results/$(1)$(if $(filter-out native,$(ENGINE)),/$(ENGINE))
define study
	@$(PY) scripts/sweep.py $(1) runs/$(2) --jobs $(JOBS) --engine $(ENGINE) \
	  --published $(or $(4),$(call results_of,$(2))); status=$$?; \
	$(PY) -m postproc publish runs/$(2) $(or $(4),$(call results_of,$(2))) $(3) || exit 1; \
	exit $$status
endef

# the study at full size: 21 runs of 19,186 disks (params/paper.table); its figures and
# comparison.md beside the seed scatter of results/seeds/ once that is published
paper: setup $(YADE_SETUP)
	$(call study,params/paper.table,paper,$(if $(wildcard results/seeds/summary.csv),--reference results/seeds))

# the study's 21 points over 3 seeds at 2,000 disks, for error bars (params/seeds.table)
seeds: setup $(YADE_SETUP)
	$(call study,params/seeds.table,seeds)

# the study under two more packing methods, beside results/seeds/ (deposition): its 21 points over 3 seeds
# at 2,000 disks by isotropic compression and by pluviation (params/methods-isotropic.table,
# params/methods-pluviation.table; about 2 and 3.5 min a row on one core), and the rain's rate at one
# point (params/methods-rate.table), in results/methods/{isotropic,pluviation,rate}/; then
# results/methods/comparison.md and its figures, from the published files alone. Each sweep resumes
# where it stopped; rows published already are not run again.
METHODS_OUT = $(call results_of,methods)
methods: setup $(YADE_SETUP)
	$(call study,params/methods-isotropic.table,methods/isotropic,,$(METHODS_OUT)/isotropic)
	$(call study,params/methods-pluviation.table,methods/pluviation,,$(METHODS_OUT)/pluviation)
	$(call study,params/methods-rate.table,methods/rate,,$(METHODS_OUT)/rate)
	$(PY) -m postproc methods $(METHODS_OUT) --method deposition=$(call results_of,seeds) \
	  --method isotropic=$(METHODS_OUT)/isotropic --method pluviation=$(METHODS_OUT)/pluviation \
	  --rate $(METHODS_OUT)/rate

# biaxial tests of deposited samples (params/biaxial.table: mu in {0.08, 0.36, 0.70} x b in {0, 0.02, 0.05, 0.10,
# 0.15} and (0.5, 0), 3 seeds, 2,000 disks; about 3 min a row on one core): the strength against b for each mu,
# and Jaky's 1 - sin(phi) beside results/seeds/' K of the same samples, in results/biaxial/
biaxial: setup $(YADE_SETUP)
	$(call study,params/biaxial.table,biaxial,$(if $(wildcard results/seeds/summary.csv),--reference results/seeds) \
	  $(if $(wildcard results/paper/summary.csv),--full-size results/paper))

# does the local damping move a biaxial test's strength? 300 disks at (b, mu) = (0, 0.5) under damping 0.05,
# 3 seeds (params/biaxial-damping.table; under a minute a row), in results/biaxial/damping/
biaxial-damping: setup $(YADE_SETUP)
	$(call study,params/biaxial-damping.table,biaxial/damping,,$(call results_of,biaxial)/damping)

# the angle of repose (params/repose.table: the same 16 points as biaxial, 3 seeds, 1,000 disks, damping 0.02),
# in results/repose/
repose: setup $(YADE_SETUP)
	$(call study,params/repose.table,repose)

# how the angle of repose depends on the damping (params/repose-damping.table: 3 points x 4 dampings x 3 seeds,
# 200 disks, a minute a row), in results/repose/damping/
repose-damping: setup $(YADE_SETUP)
	$(call study,params/repose-damping.table,repose/damping,,$(call results_of,repose)/damping)

# heaps under the study's damping 0.2, kept for reference (params/repose-d0.2.table: 4 rows of 1,000 disks at
# mu = 0.08, whose collapse phases time out creeping), in results/repose/d0.2/
repose-d0.2: setup $(YADE_SETUP)
	$(call study,params/repose-d0.2.table,repose/d0.2,,$(call results_of,repose)/d0.2)

# one (b, mu) at 1,000 to 19,186 disks, over seeds (params/size.table), with the full-size seed 1
# of results/paper/ when it is there
size: setup $(YADE_SETUP)
	$(call study,params/size.table,size)
	$(PY) -m postproc size $(call results_of,size) $(call results_of,size) \
	  $(if $(wildcard results/paper/summary.csv),results/paper)

# the mu = 0.08 plateau, (b, mu) = (0.15, 0.08), over 3 seeds at full size (params/plateau.table;
# seed 1 is results/paper/'s row) against its 3 seeds at 2,000 disks (results/seeds/)
plateau: setup $(YADE_SETUP)
	$(call study,params/plateau.table,plateau)
	$(PY) -m postproc size --b 0.15 --mu 0.08 $(call results_of,plateau) $(call results_of,plateau) \
	  $(wildcard results/seeds results/paper)

# the protocol's open choices, one at a time, against results/seeds/'s runs (params/choices.table)
choices: setup $(YADE_SETUP)
	$(call study,params/choices.table,choices)
	$(PY) -m postproc choices $(call results_of,choices) $(call results_of,choices) \
	  $(if $(wildcard results/seeds/summary.csv),results/seeds)

# the study's 7 b x 3 mu at 250 disks, one seed (params/demo.table; about 15 min on 2 cores):
# the small box the README's first figures show (those committed are YADE's: make demo ENGINE=yade)
demo: setup $(YADE_SETUP)
	$(call study,params/demo.table,demo)

# the README's figures of single runs, in results/figures/: make run's run (runs/small/) and one 200-disk heap
# under the study's damping (runs/heap/; 15 s), each one's own figures copied
FIGURE_RUNS := packing history contact_fabric fn_vs_theta fn_distribution
figures: setup $(YADE_SETUP)
	$(MAKE) --no-print-directory run ENGINE=$(ENGINE)
	$(PY) scripts/run.py engine=$(ENGINE) scenario=repose n=200 b=0.1 mu=0.36 seed=3 dt=1e-6 out=runs/heap
	$(PY) -m postproc analyze runs/heap
	@mkdir -p results/figures
	for f in $(FIGURE_RUNS); do cp $(OUT)/figures/$$f.png results/figures/run_$$f.png || exit 1; done
	cp runs/heap/figures/heap.png results/figures/repose_heap.png

# the engines against each other (every table names each row's engine, so they need YADE whatever
# ENGINE is), each in results/validation/<what>/ with compare-engines.md, the engines' means over
# seeds point by point: over the whole protocol (params/validation.table: native angle, native
# quaternion and YADE, 5 seeds x 2 points, 500 disks; about 2 min a native row and 25 min a YADE
# one), the packing methods (params/validation-methods.table), the biaxial test and the heap
# (params/validation-scenarios.table), the heap under the repose study's damping
# (params/validation-repose.table). `make validation` makes the four.
define validation_of
	$(call study,params/$(2).table,validation/$(1),,results/validation/$(1))
	$(PY) -m postproc compare-engines results/validation/$(1) --out results/validation/$(1)/compare-engines.md
endef
validation-engines: setup-yade
	$(call validation_of,engines,validation)
validation-methods: setup-yade
	$(call validation_of,methods,validation-methods)
validation-scenarios: setup-yade
	$(call validation_of,scenarios,validation-scenarios)
validation-repose: setup-yade
	$(call validation_of,repose,validation-repose)
validation: validation-engines validation-methods validation-scenarios validation-repose

# the frictionless limit (mu = 0, b = 0): 2,000 disks, seed 7, its energies at every history sample
# (scripts/energy_budget.py --samples-only, about 10 min), and 300 disks with every force's work
# booked step by step (about 2 min, a Python call per step; an interrupted budget run starts
# again); their small outputs (summaries, analyses, the budgets and their figures) in
# results/frictionless/ and results/frictionless/books-300/ (results/frictionless/<engine>/... on another engine)
FRICTIONLESS = runs/frictionless$(if $(filter-out native,$(ENGINE)),/$(ENGINE))
frictionless: setup $(YADE_SETUP)
	$(PY) scripts/energy_budget.py engine=$(ENGINE) b=0 mu=0 n=2000 seed=7 dt=1e-6 out=$(FRICTIONLESS)/n2000 --samples-only
	$(PY) scripts/energy_budget.py engine=$(ENGINE) b=0 mu=0 n=300 seed=7 dt=1e-6 out=$(FRICTIONLESS)/books-300
	$(call publish_budget,$(FRICTIONLESS)/n2000,$(call results_of,frictionless))
	$(call publish_budget,$(FRICTIONLESS)/books-300,$(call results_of,frictionless)/books-300)

# a budget run's small outputs, $(1) -> $(2)
define publish_budget
	$(PY) -m postproc analyze $(1)
	@mkdir -p $(2)/deposited
	cp $(1)/summary.json $(1)/analysis.json $(1)/energy_budget.csv $(1)/energy_budget.png $(2)/
	cp $(1)/deposited/summary.json $(1)/deposited/analysis.json $(2)/deposited/
endef

# benchmarks: ratios measured side by side (bench/RESULTS.md, bench/results.csv), on the native
# engine, YADE and Debian's LAMMPS (the outside reference; GNU time measures peak RSS).
# From an empty bench/work/ on a quiet 2-core Zen 1 VM about 90 min: real native runs of 1,000, 2,000
# and 5,000 disks on one thread and of 19,186 disks on two and on one (dt = 5e-7 s; the last two about
# 23 and 37 min), then about 19 min of measurements, tiled packings up to a million disks included; runs
# in bench/work/ made by the current native build are reused. The report is rewritten after each section, so
# a stopped bench keeps what it measured; a section that fails is reported as failed and the others still run
# (make then stops with an error). bench-quick: 200 and 500 disks, a few minutes, its report in
# bench/work/quick/ (never bench/RESULTS.md).
BENCH_DEBS := lammps time
.PHONY: bench-debs
bench-debs:
	$(call apt_install,$(BENCH_DEBS))

bench: setup-yade bench-debs
	$(PY) bench/bench.py --sizes 1000,2000,5000,19186 --throughput-sizes 5000,19186 --full-threads 2 --compare-threads 1 --reps 3

bench-quick: setup-yade bench-debs
	$(PY) bench/bench.py --quick

clean:
	rm -rf runs bench/work docs/manual/_build
