"""ds.sweep at scale: executors (threads, processes, a dask LocalCluster), checkpoints, SIGINT.

Truth: the same sweep run in this process, uninterrupted.
"""
from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import signal

import numpy as np
import pytest
import scipy.stats as st

import delaystab as ds
from delaystab.sweep import sweep

PRIMARY = ds.models.get("ehs-primary")
DISTS = {"tau0": st.uniform(0.05, 0.07), "k": st.norm(17.8, 0.5)}
FIELDS = ("abscissa", "root", "n_unstable", "on_axis", "certified", "method")


def _same(a, b):
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=f in ("abscissa", "root")), f
    for k in a.names:
        assert np.array_equal(a.parameters[k], b.parameters[k])


@pytest.fixture(scope="module")
def local():
    return sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100)


def test_threads_and_processes_give_the_same_result(local):
    with cf.ThreadPoolExecutor(2) as ex:
        _same(local, sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, executor=ex))
    with cf.ProcessPoolExecutor(2) as ex:
        r = sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, executor=ex)
    _same(local, r)
    assert r.settings["executor"] == "ProcessPoolExecutor"
    # and the answer is Prop. 2's
    assert np.array_equal(r.unstable, r.parameters["k"] * r.parameters["tau0"] > math.pi / 2)


def test_dask_local_cluster_gives_the_same_result(local, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    from delaystab.cli.main import main
    js = tmp_path / "cli.json"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        r = sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, executor=client.get_executor())
        # the command line on the same scheduler (its own client)
        code = main(["sweep", "ehs-primary", "--dist", "tau0=uniform:0.05:0.12", "--dist",
                     "k=normal:17.8:0.5", "-n", "600", "--seed", "5", "--chunk-size", "100",
                     "--scheduler", cluster.scheduler_address, "--json", str(js), "--quiet"])
    _same(local, r)
    assert code == 0
    assert json.loads(js.read_text())["probability_unstable"] == local.probability_unstable


class _Flaky:
    """A family that raises RuntimeError (a defect, not a refusal) after ``limit`` calls."""

    def __init__(self, limit=None):
        self.limit, self.calls = limit, 0

    def __call__(self, **kw):
        self.calls += 1
        if self.limit is not None and self.calls > self.limit:
            raise RuntimeError("worker lost")
        return PRIMARY.linear_dde(**kw)


def test_checkpoint_resumes_after_a_failed_chunk(local, tmp_path):
    ck = tmp_path / "run"
    nref = local.settings["reference_points"]       # one family call per reference spectrum
    fam = _Flaky(limit=nref + 250)                  # then 2.5 chunks of 100
    with pytest.raises(RuntimeError, match="worker lost"):
        sweep(fam, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    saved = sorted(p.name for p in ck.glob("chunk-*.npz"))
    assert saved == ["chunk-000000.npz", "chunk-000001.npz"]
    good = _Flaky()
    r = sweep(good, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    assert r.settings["resumed_chunks"] == 2 and r.settings["computed_chunks"] == 4
    assert good.calls == nref + 400       # only the missing chunks were computed
    _same(local, r)
    # a finished run resumes without computing anything
    again = _Flaky()
    r2 = sweep(again, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    assert again.calls == nref and r2.settings["computed_chunks"] == 0
    _same(local, r2)


def test_checkpoint_resumes_after_an_interrupt_in_the_callback(local, tmp_path):
    ck = tmp_path / "run"
    seen = []

    def stop_after_three(done, total):
        seen.append(done)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with cf.ThreadPoolExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck, executor=ex,
              progress=stop_after_three)
    n_saved = len(list(ck.glob("chunk-*.npz")))
    assert 3 <= n_saved < 6
    r = sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    assert r.settings["resumed_chunks"] == n_saved
    _same(local, r)


def test_sigint_cancels_pending_chunks(tmp_path, sigint_default):
    fam = _Flaky()
    calls_at_signal = []

    def interrupt(done, total):
        if not calls_at_signal:
            calls_at_signal.append(fam.calls)
            os.kill(os.getpid(), signal.SIGINT)

    with cf.ThreadPoolExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        sweep(fam, DISTS, 3000, seed=5, chunk_size=100, executor=ex, progress=interrupt)
    # 30 chunks: the ones still queued at the interrupt never ran
    assert fam.calls < 3000 // 2


def test_checkpoint_of_another_run_is_refused(tmp_path):
    ck = tmp_path / "run"
    sweep(PRIMARY, DISTS, 200, seed=5, chunk_size=100, checkpoint=ck)
    meta = json.loads((ck / "sweep.json").read_text())
    assert meta["n"] == 200 and meta["model"] == "ehs-primary"
    with pytest.raises(ValueError, match="different sweep.*'seed'"):
        sweep(PRIMARY, DISTS, 200, seed=6, chunk_size=100, checkpoint=ck)
    with pytest.raises(ValueError, match="different sweep.*'distributions'"):
        sweep(PRIMARY, {"tau0": st.uniform(0.05, 0.08), "k": st.norm(17.8, 0.5)}, 200, seed=5,
              chunk_size=100, checkpoint=ck)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="non-empty directory"):
        sweep(PRIMARY, DISTS, 200, checkpoint=other)
    assert (other / "notes.txt").read_text() == "mine"
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        sweep(PRIMARY, DISTS, 200, checkpoint=f)


def test_corrupt_chunk_file_is_recomputed(local, tmp_path):
    ck = tmp_path / "run"
    sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    (ck / "chunk-000002.npz").write_bytes(b"not an npz")
    r = sweep(PRIMARY, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)
    assert r.settings["computed_chunks"] == 1
    _same(local, r)


def test_progress_callback_counts_samples():
    seen = []
    sweep(PRIMARY, DISTS, 250, chunk_size=100, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(100, 250), (200, 250), (250, 250)]


class _DiesAt:
    """A family whose worker process dies (os._exit, no exception, no cleanup) when it meets one
    given sample: a killed worker, as an out-of-memory kill or a lost node would leave it."""

    def __init__(self, tau0):
        self.tau0 = tau0

    def __call__(self, **kw):
        if kw.get("tau0") == self.tau0 and os.getpid() != _PARENT:
            os._exit(3)
        return PRIMARY.linear_dde(**kw)


_PARENT = os.getpid()


def test_checkpoint_resumes_after_a_worker_dies(local, tmp_path):
    ck = tmp_path / "run"
    fam = _DiesAt(float(local.parameters["tau0"][350]))       # a sample of chunk 3 of 6
    with cf.ProcessPoolExecutor(1) as ex, pytest.raises(cf.process.BrokenProcessPool):
        sweep(fam, DISTS, 600, seed=5, chunk_size=100, checkpoint=ck, executor=ex)
    saved = sorted(p.name for p in ck.glob("chunk-*.npz"))
    assert saved[:3] == ["chunk-000000.npz", "chunk-000001.npz", "chunk-000002.npz"]
    assert "chunk-000003.npz" not in saved
    r = sweep(_DiesAt(None), DISTS, 600, seed=5, chunk_size=100, checkpoint=ck)   # same family
    assert r.settings["resumed_chunks"] == len(saved)
    _same(local, r)
