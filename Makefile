# Shortcuts for developers; CI and the README use ./setup.sh and ./test.sh directly.
.PHONY: setup lint typecheck test test-fast bench

setup:
	./setup.sh

lint:
	.venv/bin/ruff check .

typecheck:
	.venv/bin/mypy

test:
	./test.sh

# Everything but the tests marked slow (a few minutes instead of the full run).
test-fast:
	./test.sh -m "not slow"

bench:
	.venv/bin/python benchmarks/bench_sim.py
	.venv/bin/python benchmarks/bench_uvg.py
	.venv/bin/python benchmarks/bench_nmpc.py
	.venv/bin/python benchmarks/bench_graph.py
