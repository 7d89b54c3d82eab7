# The two commands of the README:
#   make demo   set up .venv and run the main job on the bundled sample (outputs in out/)
#   make test   set up .venv, the external consumers (.tools/), lint, and run the whole test suite
# Both work on a fresh clone of this repository on a fresh machine of this kind. For development:
#   make bench  run the benchmarks and print them against benchmarks/baseline.json
#               (speeds as ratios to the baseline's tree, measured side by side in the same run;
#               BENCH="rig skull" picks others)

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
SAMPLE := samples/meshmonk_face/face.ply

# make fuzz   fuzz each reader (obj, ply, gltf, usd) for FUZZ_SECONDS seconds in turn (corpus in
#             fuzz/corpus/<format>, crashes in fuzz/crashes/); needs the fuzz extra (atheris)
FUZZ_SECONDS ?= 60
FUZZ_FORMATS := obj ply gltf usd

.PHONY: demo test setup consumers bench clean fuzz

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

setup: $(PY)
	$(PY) -m pip install --quiet ".[test,train,batch]"
	$(PY) -m pip check

consumers:
	bash .ci/consumers.sh

demo: setup
	mkdir -p out
	$(VENV)/bin/usdautorig info $(SAMPLE)
	$(VENV)/bin/usdautorig rig $(SAMPLE) -o out/face.usdc --gltf out/face.glb \
		--preview out/face_sheet.png --report out/face_report.json
	$(VENV)/bin/usdautorig validate out/face.usdc
	$(VENV)/bin/usdautorig validate out/face.glb

test: setup consumers
	$(VENV)/bin/ruff check .
	PYTHONPATH=$(CURDIR) $(VENV)/bin/lint-imports
	bash .ci/pytest.sh $(PY)

fuzz: $(PY)
	$(PY) -m pip install --quiet ".[fuzz]"
	mkdir -p fuzz/crashes
	set -e; for f in $(FUZZ_FORMATS); do \
		echo "fuzz: $$f for $(FUZZ_SECONDS) s"; \
		PYTHONPATH=$(CURDIR):$(CURDIR)/fuzz nice -n 10 $(PY) fuzz/fuzz_$$f.py fuzz/corpus/$$f \
			-max_total_time=$(FUZZ_SECONDS) -timeout=30 -rss_limit_mb=3000 \
			-artifact_prefix=fuzz/crashes/$$f- -print_final_stats=1; \
	done

BENCH ?=
bench: setup
	$(PY) -m pip install --quiet ".[bench]"
	$(PY) benchmarks/harness.py $(BENCH)

clean:
	rm -rf $(VENV) out build *.egg-info
