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
	@echo "== agg launch graphs/demo.yaml (players -> three_view -> recorder; each rock's mass echoed)"
	@$(DEMO_ENV) $(AGG) launch graphs/demo.yaml
	@echo "== what the graph recorded"
	@$(AGG) bag info out/demo/recorded
	@echo "== measured against the ground truth of bags/sim_conveyor"
	@$(PY) tools/demo_conveyor_report.py out/demo/recorded bags/sim_conveyor/ground_truth.json
	@echo "== agg launch graphs/stockpile_2d.yaml (stockpile photos -> stockpile_2d -> recorder; the run's size summaries echoed)"
	@rm -rf out/stockpile_2d
	@$(DEMO_ENV) $(AGG) launch graphs/stockpile_2d.yaml
	@echo "== gradation report of the recorded results (histograms and percent passing, truth dashed)"
	@$(AGG) report out/stockpile_2d/results --out out/demo/stockpile_2d_report --truth bags/sim_stockpile_photos/ground_truth.json
	@echo "== the main job: agg launch graphs/lidar_stockpile.yaml (LiDAR stockpile scan -> stockpile_seg3d -> shape_completion -> recorder; the stockpile's gradation reports echoed)"
	@rm -rf out/lidar_stockpile
	@$(DEMO_ENV) $(AGG) launch graphs/lidar_stockpile.yaml
	@echo "== what the graph recorded"
	@$(AGG) bag info out/lidar_stockpile/results
	@echo "== the segmented scan against the bag's per-point truth"
	@$(PY) tools/demo_seg3d_report.py out/lidar_stockpile/results bags/sim_lidar_stockpile --png out/demo/stockpile_seg3d.png
	@echo "== the completed rocks against the bag's per-rock truth; pictures of the segmented and completed pile"
	@$(PY) tools/demo_stockpile_report.py out/lidar_stockpile/results bags/sim_lidar_stockpile --out out/demo/lidar_stockpile
	@echo "== stockpile report: 3D gradations of the rocks with SP >= 0.75 (truth dashed), pile pictures"
	@$(AGG) report out/lidar_stockpile/results --out out/demo/lidar_stockpile_report \
		--truth out/demo/lidar_stockpile/truth.json --picture out/demo/lidar_stockpile/pile.png \
		--title "LiDAR stockpile: segmented, completed, SP >= 0.75"
	@echo "== the UAV job: agg launch graphs/uav_stockpile.yaml (UAV orbit images -> multiview_reconstruction -> stockpile_seg3d -> shape_completion -> recorder; the gradation reports echoed)"
	@rm -rf out/uav_stockpile
	@$(DEMO_ENV) $(AGG) launch graphs/uav_stockpile.yaml
	@echo "== the reconstruction against the orbit's true surfaces"
	@$(AGG) eval recon --results out/uav_stockpile/results --truth bags/sim_uav_orbit
	@echo "== the completed rocks against the orbit's per-rock truth; pictures"
	@$(PY) tools/demo_stockpile_report.py out/uav_stockpile/results bags/sim_uav_orbit --out out/demo/uav_stockpile
	@$(AGG) report out/uav_stockpile/results --out out/demo/uav_stockpile_report \
		--truth out/demo/uav_stockpile/truth.json --picture out/demo/uav_stockpile/pile.png \
		--title "UAV stockpile: reconstructed, segmented, completed, SP >= 0.75"

# Two workers, a test file each (pytest-xdist; each test's graph on a ROS domain of its
# worker's own, agg_tools.testing), the slowest files first (tests/conftest.py): on 2 cores
# the suite takes about half the time of one process. Every run ends with its slowest tests
# (--durations), so a CI log shows where the time went.
PYTEST_PARALLEL := -n 2 --dist loadfile --no-loadscope-reorder --durations=30 --durations-min=15

test: setup
	@$(PY) -m pytest -q -ra $(PYTEST_PARALLEL)

test-fast: setup
	@$(PY) -m pytest -q -ra $(PYTEST_PARALLEL) -m "not slow"

bench: setup
	@$(DEMO_ENV) $(PY) tools/bench_transport.py
	@$(PY) tools/bench_world.py
	@$(PY) tools/bench_box.py
	@$(PY) tools/bench_three_view.py
	@$(PY) tools/bench_seg2d.py
	@$(PY) tools/bench_seg3d.py
	@$(PY) tools/bench_multiview.py
	@$(DEMO_ENV) $(PY) tools/bench_stockpile.py
	@$(PY) tools/bench_recorder_kill.py
	@echo "== sustained load, 10 minutes each (three_view at 10 Hz of 1.2 MP triplets; recorder at 10 Hz of 200k-point clouds)"
	@$(PY) tools/load_three_view.py --duration 600
	@$(PY) tools/load_recorder.py --duration 600

lint: setup
	@$(VENV)/bin/ruff check src tests tools

demo-bag: setup
	@$(PY) tools/make_demo_bag.py

bags: setup
	@$(AGG) sim bags --out bags

docs: setup
	@$(AGG) docs

docs-renders: setup
	@$(PY) tools/make_docs_renders.py

clean:
	rm -rf build out
