"""grin.render split over processes through Python exchanges (the `share` that the ParaView
plugin fills from vtkMultiProcessController; docs/mpi.md), the processes simulated by threads:
each traces its share of the photon batches, and the result is bitwise the one-process one, on
every process with an allgather only, on rank 0 with a gather. A fault in an exchange is an
error naming it, not a silent image."""

import pathlib
import threading

import numpy as np
import pytest

import grin

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENE = ROOT / "data" / "scenes" / "stepped_fiber_led.json"


class ThreadExchange:
    """MPI_Allgatherv between threads: every call waits for all ranks."""

    def __init__(self, ranks):
        self.ranks = ranks
        self.slots = [None] * ranks
        self.barrier = threading.Barrier(ranks)
        self.calls = [0] * ranks

    def allgather(self, rank, mine):
        self.calls[rank] += 1
        self.slots[rank] = bytes(mine)
        self.barrier.wait()
        out = list(self.slots)
        self.barrier.wait()  # nobody writes the next round's slot before all have read
        return out


class Share:
    def __init__(self, ex, rank, to_root):
        self.ex, self.rank, self.ranks = ex, rank, ex.ranks
        self.gather = (lambda mine: self._gather(mine)) if to_root else None

    def allgather(self, mine):
        return self.ex.allgather(self.rank, mine)

    def _gather(self, mine):
        out = self.ex.allgather(self.rank, mine)
        return out if self.rank == 0 else []


def split_run(scene, ranks, to_root):
    ex = ThreadExchange(ranks)
    results, errors = [None] * ranks, []

    def run(r):
        try:
            results[r] = grin.render(scene, 6000, seed=3, threads=1, share=Share(ex, r, to_root))
        except Exception as e:  # noqa: BLE001 (reported by the test)
            errors.append(e)

    threads = [threading.Thread(target=run, args=(r,)) for r in range(ranks)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert min(ex.calls) > 0  # the exchanges were used
    return results


@pytest.mark.parametrize("ranks", [2, 3])
def test_split_render_is_the_one_process_render(ranks):
    scene = grin.Scene.load(SCENE)
    one = grin.render(scene, 6000, seed=3, threads=1)
    for to_root in (False, True):
        results = split_run(scene, ranks, to_root)
        for r, res in enumerate(results):
            if to_root and r > 0:
                # No batch sums reach the other processes.
                assert all(not np.any(rec.irradiance) for rec in res.receivers)
                continue
            for a, b in zip(one.receivers, res.receivers):
                assert np.array_equal(a.irradiance, b.irradiance)
                assert np.array_equal(a.sigma, b.sigma)
                assert np.array_equal(a.illuminance, b.illuminance)
            assert one.total == res.total


def test_a_failing_exchange_stops_the_run_with_its_message():
    class Broken:
        rank, ranks, gather = 0, 2, None

        def allgather(self, mine):
            raise RuntimeError("the network is down")

    with pytest.raises(grin.GrinError, match="the network is down"):
        grin.render(grin.Scene.load(SCENE), 2000, threads=1, share=Broken())


def test_a_share_must_name_a_rank_among_its_processes():
    class Bad:
        rank, ranks, gather = 2, 2, None

        def allgather(self, mine):
            return [mine, mine]

    with pytest.raises(ValueError, match="rank"):
        grin.render(grin.Scene.load(SCENE), 2000, threads=1, share=Bad())
