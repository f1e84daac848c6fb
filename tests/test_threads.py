"""Simulations in threads keep their own SUNDIALS messages (issue 15: stderr capture was process-wide).

A failing run's message dates the failure from what SUNDIALS printed; with
several simulations running at once in threads (a Dask worker with
``threads_per_worker > 1``) every failing run must still carry its own time.
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import flexmanip as fm


@pytest.fixture(scope="module")
def model():
    link = fm.LinkParams(0.8, 1.2, 40.0, n_elements=2, hub_radius=0.05, hub_inertia=2e-3)
    return fm.FlexibleManipulator(fm.ManipulatorParams((link,), (fm.JointParams(shaft_inertia=5e-3),),
                                                       gravity=0.0))


def _job(model, step_time):
    """A quiet arm hit by a torque step at ``step_time``: with 20 steps per interval it fails right there."""
    t = np.linspace(0.0, 0.2, 101)
    if step_time is None:
        return None, fm.simulate(model, t, fm.Sine(0.3, 3.0))
    return step_time, fm.simulate(model, t, fm.Step(0.2, step_time), integrator="cvodes", max_num_steps=20)


def _job_from_params(params, step_time):
    return _job(fm.FlexibleManipulator(params, compile=False), step_time)


def _check(results):
    for step_time, r in results:
        if step_time is None:
            assert r.success, r.message
            continue
        assert r.status == "step_failure", r.message
        t_fail = float(r.message.split("failed at t = ")[1].split(" s")[0])
        assert abs(t_fail - step_time) <= 0.0021, (step_time, r.message)


def test_threaded_failures_keep_their_own_time(model):
    jobs = [0.05, None, 0.1, 0.15, None, 0.07]
    _job(model, None)                                   # build/compile once, outside the threads
    stderr = sys.stderr
    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(lambda s: _job(model, s), jobs))
    _check(results)
    assert sys.stderr is stderr                         # the router is removed when nobody captures


def test_dask_threads(model):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        # a model holds CasADi functions, which do not pickle: each task builds its own from the params
        futures = [client.submit(_job_from_params, model.params, s, pure=False) for s in (0.05, 0.1, None, 0.15)]
        _check(client.gather(futures))


def test_capture_is_per_thread():
    """While one thread captures, another thread's stderr output still reaches the real stream."""
    import importlib
    import threading

    sim = importlib.import_module("flexmanip.integrators.sundials")
    entered, done = threading.Event(), threading.Event()
    boxes = {}

    def worker():
        with sim.capture_stderr() as box:
            print("from the worker", file=sys.stderr)
            entered.set()
            done.wait(5)
        boxes["worker"] = "".join(box)

    real = sys.stderr
    th = threading.Thread(target=worker)
    th.start()
    entered.wait(5)
    assert sys.stderr is not real and sys.stderr.encoding == real.encoding   # the router delegates
    with sim.capture_stderr() as mine:
        print("from the main thread", file=sys.stderr)
    done.set()
    th.join(5)
    assert boxes["worker"].strip() == "from the worker"
    assert "".join(mine).strip() == "from the main thread"
    assert sys.stderr is real
