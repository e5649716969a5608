"""Fuzzes every reader of issue 24 for a stated number of inputs, in worker processes,
and reports per reader: inputs executed, refusals, harmless acceptances, crashes,
tracebacks, hangs, silent acceptances and executions per second.

    python benches/fuzz.py --inputs 1000000 [--seed 0] [--workers 2] [--max-seconds S]

The inputs are split evenly over the readers (run file, JSON run form, network file,
NEAT config, road file), half value and half byte mutations each, in tasks of
``--chunk`` inputs dealt out in turn, so that a run stopped by ``--max-seconds`` has
fuzzed every reader alike. Each task is a seeded hypothesis run in a worker process
(what is fuzzed, and how each outcome is judged: ``tests/fuzz_targets.py``); a worker
that dies is a crash, one silent past its time limit a hang, and each is restarted with
the rest of its task. Every failure's input goes to ``--findings`` (default
``/tmp/fuzz_findings``) beside a one-line ``.txt`` saying what happened.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import select
import subprocess
import sys
import tempfile
import time
import warnings
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent / "tests"
sys.path.insert(0, str(TESTS))

import fuzz_targets as ft  # noqa: E402 - found through the tests folder

#: How long a worker may go without a word before it counts as hung (s).
SILENCE = ft.TIME_LIMIT * 3 + 20
#: Most memory a worker may take (bytes): a reader that asks for more gets MemoryError.
MEMORY = 3 * 1024**3


# --- the worker ----------------------------------------------------------------------------


def worker(corpus: Path, scratch: Path) -> None:
    """Reads tasks (JSON lines: id, target, inputs, seed) from stdin, runs each, and
    writes a progress line now and then and one result line per task to stdout."""
    with contextlib.suppress(ValueError, OSError):  # a reader's memory bomb: MemoryError
        resource.setrlimit(resource.RLIMIT_DATA, (MEMORY, MEMORY))
    warnings.simplefilter("ignore")  # numpy's casts of hostile values, hypothesis' reprs
    targets = ft.targets(ft.Corpus(corpus))
    out = sys.stdout
    print(json.dumps({"ready": True}), file=out, flush=True)
    for line in sys.stdin:
        task = json.loads(line)
        target = targets[task["target"]]
        tally = ft.Tally()
        began = last = time.perf_counter()
        add = tally.add

        def counting(result: ft.Result, case: ft.Case, add=add, tally=tally) -> None:
            nonlocal last
            add(result, case)
            now = time.perf_counter()
            if now - last > 1.0:
                last = now
                done = {"counts": dict(tally.counts), "categories": dict(tally.categories)}
                print(json.dumps({"progress": done}), file=out, flush=True)

        tally.add = counting  # type: ignore[method-assign]
        ft.fuzz(target, task["inputs"], task["seed"], scratch, tally)
        result = {
            "id": task["id"],
            "counts": dict(tally.counts),
            "categories": dict(tally.categories),
            "findings": {k: [d.hex(), text] for k, (d, text) in tally.findings.items()},
            "seconds": time.perf_counter() - began,
        }
        print(json.dumps(result), file=out, flush=True)


# --- the parent ----------------------------------------------------------------------------


@dataclass
class Task:
    id: int
    target: str
    inputs: int
    seed: int


@dataclass
class Worker:
    process: subprocess.Popen
    scratch: Path
    task: Task | None = None
    #: Its task's counts and categories so far, as last told.
    done: dict = field(default_factory=dict)
    heard: float = field(default_factory=time.monotonic)
    buffer: bytes = b""


def start(corpus: Path, scratch: Path) -> Worker:
    scratch.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, __file__, "--worker", "--corpus", str(corpus)]
    process = subprocess.Popen(
        [*command, "--scratch", str(scratch)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    return Worker(process, scratch)


def plan(inputs: int, chunk: int, seed: int, names: list[str]) -> deque[Task]:
    """``inputs`` split evenly over ``names``, in tasks of ``chunk``, dealt in turn."""
    share = {name: inputs // len(names) + (i < inputs % len(names)) for i, name in enumerate(names)}
    tasks: deque[Task] = deque()
    k = 0
    while any(share.values()):
        for name in names:
            n = min(chunk, share[name])
            if n:
                tasks.append(Task(k, name, n, seed * 1_000_003 + k))
                share[name] -= n
                k += 1
    return tasks


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=10_000, help="inputs in all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=1000, help="inputs per task")
    parser.add_argument("--readers", default=",".join(ft.READERS), help="which, comma-separated")
    parser.add_argument("--max-seconds", type=float, default=None, help="stop dealing tasks then")
    parser.add_argument("--findings", type=Path, default=ft.FINDINGS)
    parser.add_argument("--json", type=Path, default=None, help="also write the tallies here")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--corpus", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--scratch", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.corpus, args.scratch)
        return 0
    tallies, seconds, wall = fuzz_all(
        args.inputs, args.seed, args.workers, args.chunk, args.readers.split(","), args.max_seconds
    )
    report(tallies, seconds, wall, args)
    return 1 if any(t.counts[o] for t in tallies.values() for o in ft.FAILURES) else 0


def fuzz_all(
    inputs: int,
    seed: int,
    workers: int,
    chunk: int,
    readers: list[str],
    max_seconds: float | None = None,
) -> tuple[dict[str, ft.Tally], Counter, float]:
    """Fuzzes ``readers`` for ``inputs`` in all in ``workers`` processes: each target's
    tally, the worker seconds each took, and the wall time."""
    names = [f"{r}/{how}" for r in readers for how in ("values", "bytes")]
    with tempfile.TemporaryDirectory(prefix="gacar-fuzz-") as folder:
        root = Path(folder)
        corpus = ft.make_corpus(root / "corpus").folder
        tallies = {name: ft.Tally() for name in names}
        seconds: Counter = Counter()
        began = time.monotonic()
        tasks = plan(inputs, chunk, seed, names)
        pool = [start(corpus, root / f"w{i}") for i in range(workers)]
        try:
            run_tasks(pool, tasks, tallies, seconds, corpus, root, max_seconds, began)
        finally:
            for w in pool:
                w.process.kill()
                w.process.wait()
        return tallies, seconds, time.monotonic() - began


def run_tasks(
    pool: list[Worker],
    tasks: deque[Task],
    tallies: dict[str, ft.Tally],
    seconds: Counter,
    corpus: Path,
    root: Path,
    max_seconds: float | None,
    began: float,
) -> None:
    """Deals ``tasks`` to the workers until all are done (or ``max_seconds`` have gone:
    then the tasks under way finish), restarting any worker that dies or hangs."""
    ready = set()
    next_seed = 10**9

    def deal(w: Worker) -> None:
        if tasks and (max_seconds is None or time.monotonic() - began < max_seconds):
            w.task, w.done, w.heard = tasks.popleft(), {}, time.monotonic()
            line = {"id": w.task.id, "target": w.task.target}
            line |= {"inputs": w.task.inputs, "seed": w.task.seed}
            w.process.stdin.write((json.dumps(line) + "\n").encode())
            w.process.stdin.flush()
        else:
            w.task = None

    while True:
        busy = [w for w in pool if w.task is not None or id(w) not in ready]
        if not busy:
            return
        streams = {w.process.stdout.fileno(): w for w in busy}
        readable, _, _ = select.select(list(streams), [], [], 1.0)
        for fd in readable:
            w = streams[fd]
            data = os.read(fd, 1 << 20)
            if not data:
                next_seed += 1
                restart(w, pool, tasks, tallies, corpus, root, "crash", next_seed)
                continue
            w.buffer += data
            while b"\n" in w.buffer:
                line, w.buffer = w.buffer.split(b"\n", 1)
                message = json.loads(line)
                w.heard = time.monotonic()
                if "ready" in message:
                    ready.add(id(w))
                    deal(w)
                elif "progress" in message:
                    w.done = message["progress"]
                else:
                    task = w.task
                    assert task is not None and message["id"] == task.id
                    tally = ft.Tally(Counter(message["counts"]), Counter(message["categories"]))
                    tally.findings = {
                        k: (bytes.fromhex(d), text) for k, (d, text) in message["findings"].items()
                    }
                    tallies[task.target].merge(tally)
                    seconds[task.target] += message["seconds"]
                    deal(w)
        now = time.monotonic()
        for w in list(pool):
            if w.task is not None and now - w.heard > SILENCE:
                next_seed += 1
                restart(w, pool, tasks, tallies, corpus, root, "hang", next_seed)
                ready.discard(id(w))


def restart(
    w: Worker,
    pool: list[Worker],
    tasks: deque[Task],
    tallies: dict[str, ft.Tally],
    corpus: Path,
    root: Path,
    outcome: str,
    seed: int,
) -> None:
    """Counts a dead or hung worker's input as a crash or a hang (its input kept), puts
    the rest of its task back, and starts a new worker in its place."""
    w.process.kill()
    w.process.wait()
    task = w.task
    if task is None:
        raise RuntimeError(f"a fuzzing worker ended before its first task ({outcome})")
    target = task.target
    found = sorted(w.scratch.glob(f"input-{target.replace('/', '-')}.*"))
    data = found[0].read_bytes() if found else b""
    tally = ft.Tally(Counter(w.done.get("counts", {})), Counter(w.done.get("categories", {})))
    code = w.process.returncode
    case = ft.Case(data, f"{target}: the worker {'died' if outcome == 'crash' else 'hung'}", str)
    tally.add(ft.Result(outcome, f"exit {code}", f"exit status {code}"), case)
    tallies[target].merge(tally)
    left = task.inputs - sum(tally.counts.values())
    if left > 0:
        tasks.appendleft(Task(task.id, target, left, seed))
    fresh = start(corpus, w.scratch)
    pool[pool.index(w)] = fresh


def report(tallies: dict[str, ft.Tally], seconds: Counter, wall: float, args) -> None:
    columns = ["inputs", "refused", "accepted", "crash", "traceback", "hang", "silent", "exec/s"]
    print(f"fuzzed {sum(sum(t.counts.values()) for t in tallies.values()):,} inputs in "
          f"{wall:.0f} s with {args.workers} workers (seed {args.seed})")  # fmt: skip
    print(f"{'reader':<16}" + "".join(f"{c:>11}" for c in columns))
    readers: dict[str, list[str]] = {}
    for name in tallies:
        readers.setdefault(name.split("/")[0], []).append(name)
    rows = [(n, [n]) for n in tallies] + [(r, names) for r, names in readers.items()]
    for label, names in rows:
        counts: Counter = sum((tallies[n].counts for n in names), Counter())
        busy = sum(seconds[n] for n in names)
        total = sum(counts.values())
        cells = [total] + [counts[o] for o in ft.OUTCOMES]
        rate = f"{total / busy:,.0f}" if busy else "-"
        print(f"{label:<16}" + "".join(f"{c:>11,}" for c in cells) + f"{rate:>11}")
    print("(exec/s: inputs per second of one worker's time; readers' totals last)")
    print("categories:")
    for name, tally in tallies.items():
        for category, n in sorted(tally.categories.items(), key=lambda kv: -kv[1]):
            if not category.startswith("refused"):
                print(f"  {name:<16}{n:>10,}  {category}")
    findings = []
    for name, tally in tallies.items():
        findings += ft.write_findings(name.replace("/", "-"), tally, args.findings)
    if findings:
        print(f"findings ({len(findings)}, inputs and one-line .txt in {args.findings}):")
        for path in findings:
            print("  " + path.with_suffix(".txt").read_text().strip()[:300])
    if args.json:
        data = {
            name: {
                "counts": dict(t.counts),
                "categories": dict(t.categories),
                "seconds": seconds[name],
            }
            for name, t in tallies.items()
        }
        args.json.write_text(json.dumps({"wall": wall, "targets": data}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
