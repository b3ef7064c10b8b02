# pt-codegen -- `make demo` sets everything up and runs the paper's default design;
# `make test` runs the test suite.  Both create .venv where it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PY     := $(BIN)/python
PTC    := $(BIN)/pt-codegen
STAMP  := $(VENV)/.installed
DEMO   := out/demo
SWEEP_DEMO := out/sweep-demo
# The designs committed under generated/ (scheme:preset), and those also committed in float32.
GENERATED_DESIGNS := pteso_ptsmc:sim-a pteso_ptsmc:sim-b pteso_ptsmc:exp \
                     spteso_ptnsmc:sim-a spteso_ptnsmc:exp fteso_csmc:exp
GENERATED_SINGLE  := pteso_ptsmc:sim-a pteso_ptsmc:exp

.PHONY: setup demo test test-ci-slow test-slow test-mutants test-sanitize longrun float32-report generated results sampled reproduce conditions cross bench bench-sampled sweep-demo sweep-bench sweep-startup sweep-scaling sweep-study pil pil-short elementary-report clean help robustness cross-isa misra tune-docs tune-exp tune-sim-a reproduce-tuned

help:
	@echo "make demo       set up .venv, generate + verify + simulate pteso_ptsmc sim-a (results in $(DEMO)/)"
	@echo "make test       run the default test suite"
	@echo "make test-slow  run the long tests (-m slow)"
	@echo "make test-ci-slow  the tests marked long (over ~5 s each), which CI runs beside make test"
	@echo "make test-mutants  plant every defect of the mutation suite; score -> docs/mutants.md"
	@echo "make generated  regenerate the committed designs in generated/"
	@echo "make results    rebuild docs/results.md (simulation table)"
	@echo "make sampled    rebuild docs/sampled.md and docs/sampled/*.png (the sampled-data law)"
	@echo "make reproduce  rebuild docs/reproduction/ (the paper's comparisons, Figures 5-9, Table 2; TUNED=DIR adds the tuned table)"
	@echo "make conditions rebuild docs/conditions/ (Lyapunov and sampled-data gain conditions per preset)"
	@echo "make test-sanitize  back-to-back suite with the C built with -fsanitize=address,undefined"
	@echo "make longrun    24 h at 10 kHz (8.64e8 steps) of the generated C in closed loop (slow)"
	@echo "make float32-report  rerun tools/float32_report.py -> docs/float32.md"
	@echo "make cross      build every generated design for a Cortex-M4F and the host; sizes and stack -> docs/embedded.md"
	@echo "make bench      generated step vs CasADi's generated code (time, callgrind) -> docs/benchmark.md"
	@echo "make elementary-report  measure the generated exp, expm1, cos, sin, tanh against mpmath -> docs/elementary.md"
	@echo "make pil-short  the PIL alone (every committed design, both CPUs, bit for bit; no CasADi, no doc): CI's version"
	@echo "make pil        every committed design on an emulated Cortex-M4F and M7 (QEMU), bit for bit; cost -> docs/embedded.md"
	@echo "make misra      cppcheck's MISRA C:2012 addon on every committed design -> docs/misra.md"
	@echo "make cross-isa  every committed design: gcc/clang -O0/-O3 on x86-64, i686, aarch64, riscv64, ppc64le, s390x (qemu-user), bit for bit -> docs/embedded.md"
	@echo "make sweep-demo a k0 x k1 gain grid over a +-20% true plant on Dask (results in $(SWEEP_DEMO)/)"
	@echo "make sweep-startup  sweep start-up: command to first chunk, whole 2-run sweep (fresh LocalCluster, warm scheduler) -> docs/sweep.md"
	@echo "make robustness the robustness scoreboard of the deployed loop (noise, delay, model error) -> docs/robustness.md"
	@echo "make tune-docs  the pt-codegen tune runs of docs/tune.md -> docs/tune/ (tune-exp included)"
	@echo "make tune-exp   the three schemes tuned on the simulated stage (exp), same budget/span/seed -> docs/tune/exp-stage/"
	@echo "make reproduce-tuned  tune-exp, then make reproduce TUNED=docs/tune/exp-stage (both Table 2 analogues)"
	@echo "make sweep-bench  sweep throughput vs simulate --rate sampled, 1 and 2 workers, a 12500-run sweep -> docs/sweep.md"
	@echo "make sweep-scaling  2-worker throughput over twice 1 worker's (target 90 %), with uptime -> docs/sweep.md"
	@echo "make sweep-study  10^5-run Monte Carlo: 27 plants, noise, gains; predicted vs observed boundary -> docs/sweep.md"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(PTC) generate pteso_ptsmc --preset sim-a --out $(DEMO)
	$(PTC) verify $(DEMO)/pteso_ptsmc_sim_a
	$(PTC) simulate pteso_ptsmc --preset sim-a --rate continuous --metrics-json $(DEMO)/continuous.json --plot $(DEMO)/continuous.png
	$(PTC) simulate pteso_ptsmc --preset sim-a --rate sampled --metrics-json $(DEMO)/sampled.json --plot $(DEMO)/sampled.png
	@echo "$(PTC) conditions pteso_ptsmc --preset sim-a --markdown $(DEMO)/conditions.md   (last lines)"
	@$(PTC) conditions pteso_ptsmc --preset sim-a --markdown $(DEMO)/conditions.md | tail -n 2
	@echo
	@echo "demo results in $(DEMO)/: generated C and Python reference in $(DEMO)/pteso_ptsmc_sim_a/,"
	@echo "metrics in $(DEMO)/continuous.json and $(DEMO)/sampled.json, plots in $(DEMO)/*.png,"
	@echo "gain conditions in $(DEMO)/conditions.md (the default implicit law: its sampled-data conditions hold at 10 kHz; the paper's law (26), --controller explicit, breaks Ts*Gamma2max*(k1 + k2/k0) < 2: 3.53)"

test: $(STAMP)
	$(BIN)/pytest -q -n auto --dist worksteal

# The tests marked long (over ~5 s each: end-to-end CLI runs, MISRA, the wheel install, a second
# hash seed, fuzzing): out of make test, run by CI beside it (.ci/run).
test-ci-slow: $(STAMP)
	$(BIN)/pytest -q -n auto --dist worksteal -m long

test-slow: $(STAMP)
	$(BIN)/pytest -q -n auto -m 'slow or long'

test-mutants: $(STAMP)
	nice $(PY) -m tools.mutation

# ASan inside Python needs gcc's runtime preloaded; PT_CODEGEN_SANITIZE makes pt_codegen.toolchain.build
# build every cffi module with the sanitizers (gcc only).  The standalone harness tests
# (tests/test_sanitize.py, in the default suite too) need no preload.
test-sanitize: $(STAMP)
	PT_CODEGEN_SANITIZE=address,undefined LD_PRELOAD=$$(gcc -print-file-name=libasan.so) \
	ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	TMPDIR=$$(mktemp -d) $(BIN)/pytest -q -p no:cacheprovider tests/test_verify.py tests/test_behaviour.py \
	    tests/test_properties.py tests/test_precision.py tests/test_sanitize.py

longrun: $(STAMP)
	$(BIN)/pytest -q -s -m slow tests/test_longrun.py

float32-report: $(STAMP)
	$(PY) -m tools.float32_report --out docs/float32.md

generated: $(STAMP)
	@for d in $(GENERATED_DESIGNS); do $(PTC) generate $${d%%:*} --preset $${d#*:} --out generated || exit 1; done
	@for d in $(GENERATED_SINGLE); do $(PTC) generate $${d%%:*} --preset $${d#*:} --precision single --out generated || exit 1; done

results: $(STAMP)
	$(PY) -m pt_codegen.reports.results docs/results.md

sampled: $(STAMP)
	$(PY) -m pt_codegen.reports.sampled_report docs/sampled.md

reproduce: $(STAMP)
	$(PTC) reproduce $(if $(TUNED),--tuned $(TUNED)) --out docs/reproduction

conditions: $(STAMP)
	@for p in sim-a sim-b exp; do $(PTC) conditions pteso_ptsmc --preset $$p --from-simulation both --markdown docs/conditions/pteso_ptsmc_$$p.md > /dev/null; test $$? -le 1 || exit 1; done
	@for sp in spteso_ptnsmc:sim-a spteso_ptnsmc:exp fteso_csmc:exp; do s=$${sp%%:*}; p=$${sp#*:}; $(PTC) conditions $$s --preset $$p --from-simulation both --markdown docs/conditions/$${s}_$$p.md > /dev/null; test $$? -le 1 || exit 1; done
	@echo "wrote docs/conditions/*.md"

CROSS_TOOLS := arm-none-eabi-gcc=gcc-arm-none-eabi arm-none-eabi-size=binutils-arm-none-eabi \
               /usr/lib/arm-none-eabi/include/math.h=libnewlib-arm-none-eabi clang=clang gcc=gcc
BENCH_TOOLS := valgrind=valgrind gcc=gcc clang=clang

cross: $(STAMP)
	tools/ensure_tools.sh $(CROSS_TOOLS)
	$(PY) -m tools.cross_report

PIL_TOOLS := arm-none-eabi-gcc=gcc-arm-none-eabi /usr/lib/arm-none-eabi/include/math.h=libnewlib-arm-none-eabi \
             qemu-system-arm=qemu-system-arm

# Processor-in-the-loop: every committed design on both emulated CPUs (2000 closed-loop samples
# each, compared bit for bit), then the cost table of docs/embedded.md (ours beside CasADi's code).
pil: $(STAMP)
	tools/ensure_tools.sh $(PIL_TOOLS)
	$(PY) -m tools.pil_report

pil-short: $(STAMP)
	tools/ensure_tools.sh $(PIL_TOOLS)
	@for d in generated/*/; do for c in cortex-m4f cortex-m7; do \
	    out=$$($(PTC) pil $$d --cpu $$c --timeout 300); rc=$$?; \
	    echo "$$(basename $$d) $$c: $$(echo "$$out" | tail -n 1)"; \
	    test $$rc -eq 0 || { echo "$$out"; exit 1; }; done; done

CROSS_ISA_TOOLS := gcc=gcc clang=clang i686-linux-gnu-gcc=gcc-i686-linux-gnu aarch64-linux-gnu-gcc=gcc-aarch64-linux-gnu \
                   riscv64-linux-gnu-gcc=gcc-riscv64-linux-gnu powerpc64le-linux-gnu-gcc=gcc-powerpc64le-linux-gnu \
                   s390x-linux-gnu-gcc=gcc-s390x-linux-gnu qemu-s390x=qemu-user \
                   /usr/i686-linux-gnu/lib/libc.a=libc6-dev-i386-cross /usr/aarch64-linux-gnu/lib/libc.a=libc6-dev-arm64-cross \
                   /usr/riscv64-linux-gnu/lib/libc.a=libc6-dev-riscv64-cross \
                   /usr/powerpc64le-linux-gnu/lib/libc.a=libc6-dev-ppc64el-cross /usr/s390x-linux-gnu/lib/libc.a=libc6-dev-s390x-cross

# Every committed design on six instruction sets x {gcc, clang} x {-O0, -O3} under qemu-user, 3000
# closed-loop samples compared bit for bit with the Python reference; builds cached in out/cross-isa/.
cross-isa: $(STAMP)
	tools/ensure_tools.sh $(CROSS_ISA_TOOLS)
	nice $(PY) -m tools.cross_isa

# cppcheck's MISRA C:2012 addon on every committed design -> docs/misra.md (counts by rule; the
# before column: --before DIR); tests/golden/misra.json is what tests/test_misra.py holds them to.
misra: $(STAMP)
	tools/ensure_tools.sh cppcheck=cppcheck
	nice $(PY) -m tools.misra_report --json tests/golden/misra.json

elementary-report: $(STAMP)
	$(PY) -m tools.elementary_report

bench: $(STAMP)
	tools/ensure_tools.sh $(BENCH_TOOLS)
	$(PY) -m tools.bench

bench-sampled: $(STAMP)
	tools/ensure_tools.sh $(BENCH_TOOLS)
	$(PY) -m tools.bench_sampled

# out/sweep-demo is this target's own folder: it is replaced on every run.
sweep-demo: $(STAMP)
	rm -rf $(SWEEP_DEMO)
	$(PTC) sweep pteso_ptsmc --preset sim-a --controller explicit --grid controller.k0=300:3e4:12:log --grid controller.k1=5:40:8 \
	    --grid plant.a0=2.56e6,3.2066e6,3.85e6 --workers 2 --out $(SWEEP_DEMO)
	@sed -n '/^| runs/,/^$$/p' $(SWEEP_DEMO)/summary.md
	@sed -n '/^### `sampled.sliding_loop`/,/^| fails/p' $(SWEEP_DEMO)/summary.md
	@echo "results, summary and plots in $(SWEEP_DEMO)/"

# SWEEP_BENCH_ARGS="--quiet-wait 600": wait up to 10 min for a quiet machine before each scaling run
sweep-bench: $(STAMP)
	$(PY) -m tools.sweep_bench $(SWEEP_BENCH_ARGS)

sweep-startup: $(STAMP)
	$(PY) -m tools.sweep_startup

sweep-scaling: $(STAMP)
	nice $(PY) -m tools.sweep_scaling

sweep-study: $(STAMP)
	$(PY) -m tools.sweep_study
# docs/robustness/<preset>/ are this target's own folders (the command refuses any other).
ROBUSTNESS_PRESETS := sim-a exp
robustness: $(STAMP)
	@for p in $(ROBUSTNESS_PRESETS); do nice $(PTC) robustness pteso_ptsmc --preset $$p --tradeoff --out docs/robustness/$$p; test $$? -le 1 || exit 1; done
	$(PY) -m pt_codegen.reports.robustness docs/robustness.md $(addprefix docs/robustness/,$(ROBUSTNESS_PRESETS))

# docs/tune/: the tune runs docs/tune.md reports.  tune-exp is the retuned comparison's input
# (issue 21, item 2): the three schemes on the simulated stage with the same budget, span and seed,
# the paper's Table 1 gains as every start, into one folder (exit 1, no feasible candidate, would
# be a measured result: the comparison then says so for that scheme).
TUNE = nice $(PTC) tune --quiet --seed 0
TUNE_EXP_DIR ?= docs/tune/exp-stage
TUNE_EXP_BUDGET ?= 160
TUNE_EXP_SPAN ?= 100
TUNE_EXP_SCHEMES := pteso_ptsmc spteso_ptnsmc fteso_csmc
tune-exp: $(STAMP)
	@for s in $(TUNE_EXP_SCHEMES); do $(TUNE) $$s --preset exp --plant stage --budget $(TUNE_EXP_BUDGET) \
	    --span $(TUNE_EXP_SPAN) --out $(TUNE_EXP_DIR); test $$? -le 1 || exit 1; done
tune-docs: tune-exp tune-sim-a
tune-sim-a: $(STAMP)
	$(TUNE) pteso_ptsmc --preset sim-a --budget 64 --out docs/tune/pteso_ptsmc-sim-a
	$(TUNE) pteso_ptsmc --preset sim-a --true a0=2244620,b0=68315000 --budget 64 --out docs/tune/pteso_ptsmc-sim-a-off30
# The retuned comparison end to end: the three tune runs, then docs/reproduction with both tables.
reproduce-tuned: tune-exp
	$(MAKE) reproduce TUNED=$(TUNE_EXP_DIR)

clean:
	rm -rf out build *.egg-info .pytest_cache
