# Two commands for a fresh machine (README.md):
#   make demo   set up, then run the main job (both experiments: the wok and the pour) and write their results to out/
#   make test   set up, then lint, type-check and run the tests
VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin
OUT ?= out

.PHONY: demo test lint bench evaluate clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/dualservo scene --out $(OUT)/scene
	$(BIN)/dualservo perceive --out $(OUT)/perception
	$(BIN)/dualservo run wok --out $(OUT)/wok
	$(BIN)/dualservo run pour --out $(OUT)/pour
	$(BIN)/dualservo run wok --robot pr2 --teach --out $(OUT)/pr2_wok

# The committed evaluation behind the README's results, each robot taught first (about 1 h on 2 cores;
# --resume goes on after a stop).
evaluate: $(BIN)/.installed
	$(BIN)/dualservo evaluate wok --trials 200 --first-seed 55000 --teach --workers 2 \
		--out docs/results/wok_taught_55 --resume

lint: $(BIN)/.installed
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest -q

bench: $(BIN)/.installed
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_sim.py --scene pour
	$(BIN)/python benchmarks/bench_pour.py
	$(BIN)/python benchmarks/bench_perception.py
	$(BIN)/python benchmarks/bench_control.py
	$(BIN)/python benchmarks/bench_experiment.py
	$(BIN)/python benchmarks/bench_evaluate.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
