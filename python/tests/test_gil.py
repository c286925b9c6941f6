"""Long calls release the GIL: while a scenario runs (or a sweep) in one
thread, Python code in another keeps running."""

import pathlib
import threading
import time

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main_thread_samples_during(call) -> tuple[int, float]:
    """How many times the main thread ran Python code well inside `call`
    (more than 20 ms after it began in the worker thread, before it
    returned), and the call's duration. With the GIL held for the whole
    native call, the main thread cannot run at all in that interval."""
    span = {}

    def work():
        span["start"] = time.perf_counter()
        call()
        span["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    samples = []
    worker.start()
    spins = 0
    while worker.is_alive():
        spins += 1
        if spins % 100 == 0:
            samples.append(time.perf_counter())
    worker.join()
    inside = [t for t in samples if span["start"] + 0.02 < t < span["end"]]
    return len(inside), span["end"] - span["start"]


def test_run_and_sweep_release_the_gil(tmp_path):
    scenario = cesmpc.Scenario.load(ROOT / "scenarios" / "paper-circle.toml")
    scenario.run()  # the first run also starts OpenBLAS; measure the next
    inside, duration = main_thread_samples_during(scenario.run)
    # Seen: 4 800-13 500 samples with the GIL released, about 200 with it
    # held (a build without `detach`).
    assert duration > 0.1 and inside > 1500, (inside, duration)
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'name = "s"\nbase = "{ROOT / "scenarios" / "paper-circle.toml"}"\ncontrollers = ["ces-mpc"]\n\n'
        '[[axis]]\nfield = "controller.ces-mpc.lambda"\nvalues = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5]\n'
    )
    inside, duration = main_thread_samples_during(lambda: cesmpc.sweep(sweep, threads=1))
    assert duration > 0.1 and inside > 1500, (inside, duration)
