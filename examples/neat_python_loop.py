"""Your own neat-python loop, with gacar's core as its fitness function.

neat-python's ``Population.run`` calls ``eval_genomes`` once a generation; here that
compiles the generation's genomes for the core (``compile_population``: exactly what
neat-python's ``FeedForwardNetwork`` computes, in float32) and drives all of them at once
on a new random terrain, in Rust, on all cores. A car's fitness is its checkpoint score
minus 10 for a crash. At the end the winner (neat-python's fittest genome of the run)
drives roads it has never seen, beside the hand-written driver; with a shorter
``--lifetime`` no car reaches the end of a road in training and the fittest genome is
often one that drove one road well, not every road (what ``gacar train``'s validation
terrains are for). Needs ``pip install "gacar[neat]"``; about 2 s with the defaults.

    python examples/neat_python_loop.py [--generations 20] [--lifetime 60]

(``gacar train --strategy neat`` does all this and more: validation, run files, resume.)
"""

from __future__ import annotations

import argparse

import neat

import gacar
from gacar.strategies import NEAT_DEFAULT_CONFIG
from gacar.strategies.neat_graph import compile_population


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--lifetime", type=float, default=60.0, help="seconds per drive")
    parser.add_argument("--terrains", type=int, default=20, help="unseen roads at the end")
    args = parser.parse_args()
    config = neat.Config(
        neat.DefaultGenome,
        neat.DefaultReproduction,
        neat.DefaultSpeciesSet,
        neat.DefaultStagnation,
        str(NEAT_DEFAULT_CONFIG),  # 75 genomes, 6 sensor inputs, 2 commands, tanh
    )
    generation = 0

    def eval_genomes(genomes: list, config: neat.Config) -> None:
        nonlocal generation
        track = gacar.generate_terrain(seed=generation).track()  # a new road every time
        result = gacar.Simulator(track).evaluate(
            compile_population([g for _, g in genomes], config), max_time=args.lifetime
        )
        fitness = result.checkpoint_score - 10.0 * result.crashed
        for (_, genome), value in zip(genomes, fitness, strict=True):
            genome.fitness = float(value)
        print(
            f"generation {generation:3d}: best {fitness.max():6.1f}, "
            f"{int(result.completed.sum())} of {len(genomes)} cars reached the end"
        )
        generation += 1

    population = neat.Population(config, seed=0)  # neat-python 2 seeds its own draws
    winner = population.run(eval_genomes, args.generations)
    network = compile_population([winner], config)
    tested = gacar.test_network(network, terrains=args.terrains)
    rule = gacar.test_controller(gacar.hand_written_driver, terrains=args.terrains)
    nodes, links = network.nodes[0], network.links[0]
    print(f"winner: {nodes} nodes, {links} links")
    for name, report in (("winner", tested), ("hand-written driver", rule)):
        time = report.mean_finish_time
        print(
            f"{name:>19}: {report.completion_rate:.0%} of {args.terrains} unseen roads, "
            + ("none completed" if time is None else f"mean finish {time:.1f} s")
        )


if __name__ == "__main__":
    main()
