"""Python threads and the extension: no deadlock on the first concurrent calls, the GIL released
while an engine or an analysis runs, and concurrent results equal to sequential ones."""
import threading

import numpy as np
import pytest

import ibrsim
from conftest import FRESH_TIMEOUT_S, case, run_fresh_python





@pytest.mark.parametrize("threads", [2, 4])
def test_first_simulate_calls_from_several_threads_do_not_deadlock(threads):
    # The first py::array_t used to initialise pybind11's numpy API (a function-local static whose
    # initialiser imports numpy and so lets other threads take the GIL) inside the call: a second
    # thread then blocked on the static's guard while holding the GIL. numpy must not be imported
    # before, or the import would not release the GIL.
    out = run_fresh_python(f"""
        import json, sys, threading
        import ibrsim
        n = {threads}
        barrier = threading.Barrier(n)
        summaries = [None] * n
        def work(i):
            s = ibrsim.load({case("case1")!r})
            barrier.wait()
            summary = dict(s.simulate().summary)
            summaries[i] = summary
        workers = [threading.Thread(target=work, args=(i,)) for i in range(n)]
        for t in workers:
            t.start()
        for t in workers:
            t.join()
        print(json.dumps(summaries))
    """)
    assert len(out) == threads
    assert all(s == out[0] for s in out), out
    assert out[0]["synchronism"] in ("kept", "lost")


# Whether the main thread runs while a worker thread is inside the call. With a switch interval
# of 1000 s, a thread waiting for the GIL gets it only when its holder releases it. The main thread
# waits for the GIL in Thread.start(); the worker repeats the call (at most 200 times) until the
# main thread has counted a loop iteration. If the call held the GIL, the worker would never let
# the main thread run before it ends: 0 iterations, exactly. With the GIL released during the call,
# the main thread takes it there (it has to win the GIL only once, before the worker gets it
# back): at least one iteration. No time is measured.
GIL_PROBE = """
    import json, sys, threading, time
    import ibrsim
    def ticks_during(call, max_calls=200):
        state = {"ticks": 0, "calls": 0}
        def work():
            while state["ticks"] == 0 and state["calls"] < max_calls:
                call()
                state["calls"] += 1
        sys.setswitchinterval(1000.0)
        try:
            t = threading.Thread(target=work)
            t.start()
            while t.is_alive():
                state["ticks"] += 1
                time.sleep(0.001)  # lets the worker have the GIL back when its call is over
            t.join()
        finally:
            sys.setswitchinterval(0.005)
        return state
"""


@pytest.mark.parametrize("call", [
    "ibrsim.load({case1!r}).simulate()",
    "ibrsim.load({case3!r}).set('simulation.t_end_s', 3.0).simulate()",
    "ibrsim.load({case1!r}).simulate(engine='emt')",
    "ibrsim.load({case1!r}).analyze(delta_deg=[0.0, -30.0])",
    "ibrsim.load({fig3!r}).analyze(surface=True)",
    "ibrsim.load({fig12!r}).cct(tol_s=1e-3)",
    "ibrsim.load({fig12!r}).domain(method='both', grid_points=41)",
], ids=["simulate_rms", "simulate_rms_motor", "simulate_emt", "analyze", "analyze_surface", "cct",
        "domain"])
def test_the_gil_is_released_while_the_engine_runs(call):
    call = call.format(case1=case("case1"), case3=case("case3"), fig3=case("fig3"),
                       fig12=case("fig12"))
    out = run_fresh_python(GIL_PROBE + f"""
    call = lambda: {call}
    call()  # once first: what is measured is not a first call
    print(json.dumps(ticks_during(call)))
    """)
    assert out["ticks"] >= 1, (f"the main thread never ran during {out['calls']} calls of {call}: "
                               "the call holds the GIL")


def same(a, b):
    """Exact equality of results: dicts, lists, numpy arrays and numbers, NaN equal to NaN."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
                and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return type(a) is type(b) and a == b


def in_threads(fn, n):
    """fn(i) in n threads started together; the results in order, or the first exception."""
    barrier = threading.Barrier(n)
    results, errors = [None] * n, []

    def work(i):
        try:
            barrier.wait()
            results[i] = fn(i)
        except BaseException as e:  # noqa: BLE001 -- re-raised in the main thread
            errors.append(e)

    workers = [threading.Thread(target=work, args=(i,)) for i in range(n)]
    for t in workers:
        t.start()
    for t in workers:
        t.join(FRESH_TIMEOUT_S)
    assert not any(t.is_alive() for t in workers), "a worker thread hangs"
    if errors:
        raise errors[0]
    return results


def assert_same_simulation(a, b):
    assert (a.engine, a.converter, a.events) == (b.engine, b.converter, b.events)
    assert same(dict(a.summary), dict(b.summary))
    assert same(a.columns, b.columns)
    assert same(a.waveforms, b.waveforms)


def test_concurrent_simulations_equal_sequential_ones_exactly():
    scenarios = [
        (case("case1"), {}, "rms"),
        (case("case3"), {"simulation.t_end_s": 2.0}, "rms"),
        (case("case2"), {}, "rms"),
        (case("case1"), {"converter.gfl.lvrt.strategy": "decoupled"}, "emt"),
    ]

    def run(i):
        path, overrides, engine = scenarios[i % len(scenarios)]
        s = ibrsim.load(path)
        for k, v in overrides.items():
            s.set(k, v)
        return s.simulate(engine=engine)

    n = 2 * len(scenarios)
    sequential = [run(i) for i in range(n)]
    concurrent = in_threads(run, n)
    for a, b in zip(sequential, concurrent):
        assert_same_simulation(a, b)


def test_concurrent_analyses_equal_sequential_ones_exactly():
    calls = [
        lambda: ibrsim.load(case("case1")).analyze(delta_deg=[0.0, -30.0]),
        lambda: ibrsim.load(case("fig12")).cct(tol_s=1e-3),
        lambda: ibrsim.load(case("fig12")).domain(method="reverse", grid_points=41),
        lambda: dict(ibrsim.load(case("case2")).set("converter.gfl.pll.kp", 20)
                                .cct(tol_s=1e-3, max_s=0.5, engine="emt")),
    ]

    n = 2 * len(calls)
    sequential = [calls[i % len(calls)]() for i in range(n)]
    concurrent = in_threads(lambda i: calls[i % len(calls)](), n)
    for a, b in zip(sequential, concurrent):
        assert same(a, b)


def test_one_scenario_shared_by_threads_that_set_and_simulate():
    # set() (holding the GIL) and simulate() (reading a copy of the overrides, then running without
    # the GIL) on one Scenario object from several threads: no crash, every run a valid result.
    s = ibrsim.load(case("case1"))

    def work(i):
        for k in range(5):
            s.set("converter.gfl.pll.kp", 20.0 + i + k)
            r = s.simulate()
            assert r["u_pu"].shape == (1001,)
        return len(s.overrides)

    in_threads(work, 4)
    assert len(s.overrides) == 20
