# The two commands of the README:
#   make demo   set up .venv and run the main job on the bundled sample (outputs in out/)
#   make test   set up .venv, the external consumers (.tools/) and run the whole test suite
# Both work on a fresh clone of this repository on a fresh machine of this kind.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
SAMPLE := samples/meshmonk_face/face.ply

.PHONY: demo test setup consumers clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

setup: $(PY)
	$(PY) -m pip install --quiet ".[test,batch]"
	$(PY) -m pip check

consumers:
	bash .ci/consumers.sh

demo: setup
	mkdir -p out
	$(VENV)/bin/usdautorig info $(SAMPLE)
	$(VENV)/bin/usdautorig rig $(SAMPLE) -o out/face.usda --gltf out/face.glb \
		--preview out/face_sheet.png --report out/face_report.json
	$(VENV)/bin/usdautorig validate out/face.usda

test: setup consumers
	PYTHONPATH=$(CURDIR) $(VENV)/bin/lint-imports
	bash .ci/pytest.sh $(PY)

clean:
	rm -rf $(VENV) out build *.egg-info
