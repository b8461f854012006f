"""Sweeps: many datasets x configurations in one command (`neds-slam sweep SPEC.yaml --out DIR`).

A spec (spec.py) lists datasets and configurations; the sweep is their product, one run folder each
under DIR with a stable name (plan.py). Runs go to local worker processes or to a Ray cluster
(backends.py), each one `neds-slam run` in a worker (worker.py); what finished, failed or is pending is
kept in DIR/sweep_state.json (ledger.py), so a sweep started again skips finished runs and continues
interrupted ones; the result is DIR/summary.md, summary.csv and summary.png (summary.py).
"""
