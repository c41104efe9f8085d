# The two commands of the README: `make demo` and `make test`. Both set up first.
.PHONY: setup demo test test-fast bench lint clean demo-bag bags docs-renders

VENV := .venv
PY := $(VENV)/bin/python
AGG := $(VENV)/bin/agg
# Tests and the demo run on their own graph: localhost discovery, a domain of their own.
DEMO_ENV := ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-77}

setup:
	@bash tools/setup.sh

demo: setup
	@rm -rf out/demo
	@echo "== bundled bags (simulated conveyor rig and LiDAR stockpile scan)"
	@$(AGG) bag info bags/sim_conveyor
	@echo "== agg launch graphs/demo.yaml (players -> recorder, camera calibration echo)"
	@$(DEMO_ENV) $(AGG) launch graphs/demo.yaml
	@echo "== what the graph recorded"
	@$(AGG) bag info out/demo/recorded
	@echo "== ground truth of the simulated rocks in bags/sim_conveyor (what later nodes must measure)"
	@$(PY) -c "import json; t = json.load(open('bags/sim_conveyor/ground_truth.json')); \
	[print(f\"{r['particle_id']} orientation {r['orientation']}: volume {r['volume_m3'] * 1e6:.0f} cm^3, mass {r['mass_kg']:.2f} kg, 3D FER {r['morphology']['flat_elongated_ratio']:.2f}\") for r in t['triplets']]"

test: setup
	@$(PY) -m pytest -q -ra

test-fast: setup
	@$(PY) -m pytest -q -ra -m "not slow"

bench: setup
	@$(DEMO_ENV) $(PY) tools/bench_transport.py
	@$(PY) tools/bench_world.py

lint: setup
	@$(VENV)/bin/ruff check src tests tools

demo-bag: setup
	@$(PY) tools/make_demo_bag.py

bags: setup
	@$(AGG) sim bags --out bags

docs-renders: setup
	@$(PY) tools/make_docs_renders.py

clean:
	rm -rf build out
