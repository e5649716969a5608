"""Times one batch (a population on a panel of terrains) on each evaluator backend and
checks that they give the same bits.

    python benches/backend_speed.py --population 2000 --terrains 4 --horizon 15
    python benches/backend_speed.py --ray-address HOST:PORT   # a running cluster
"""

from __future__ import annotations

import argparse
import time
from dataclasses import fields

import numpy as np

import gacar
from gacar.evaluators import make_evaluator
from gacar.simulator import Evaluation, Simulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=2000)
    parser.add_argument("--terrains", type=int, default=4)
    parser.add_argument("--horizon", type=float, default=15.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, help="local threads (default: all cores)")
    parser.add_argument("--ray-address", metavar="ADDR")
    args = parser.parse_args()
    sims = [Simulator(gacar.generate_terrain(seed=s).track()) for s in range(args.terrains)]
    rng = np.random.default_rng(0)
    genomes = rng.uniform(-1, 1, (args.population, sims[0].genome_size)).astype(np.float32)
    backends = {
        "local": make_evaluator("local", threads=args.threads),
        "ray": make_evaluator("ray", args.ray_address),
    }
    results: dict[str, list[Evaluation]] = {}
    for name, evaluator in backends.items():
        evaluator.evaluate(sims, genomes[:10], 1.0)  # warm-up (Ray: workers, object store)
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            results[name] = evaluator.evaluate(sims, genomes, args.horizon)
            times.append(time.perf_counter() - started)
        steps = sum(e.agent_steps for e in results[name])
        best = min(times)
        rate = steps / best / 1e6
        print(f"{name:6} best of {args.repeats}: {best:7.3f} s, {rate:6.2f} M steps/s")
    same = all(
        np.array_equal(getattr(a, f.name), getattr(b, f.name), equal_nan=True)
        for a, b in zip(results["local"], results["ray"], strict=True)
        for f in fields(Evaluation)
        if getattr(a, f.name) is not None
    )
    print("same bits" if same else "DIFFERENT BITS")
    for evaluator in backends.values():
        evaluator.close()


if __name__ == "__main__":
    main()
