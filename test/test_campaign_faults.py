"""Campaign faults: an unreachable scheduler, a worker killed mid-campaign, Ctrl-C."""

import json
import os
import signal
import socket
import subprocess
import sys

import pyarrow.parquet as pq

from smrac_ros.tools import campaign as tool
from support.campaigns import REPO, campaign_cmd, campaign_yaml, run, wait_for


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _members(out):
    return pq.read_table(out / "members.parquet").column("member").to_pylist()


def _chunks(out):
    return list((out / "chunks" / "members").glob("*.parquet"))


def test_an_unreachable_scheduler_is_a_clear_error_within_seconds(tmp_path):
    port = _free_port()                                  # nothing listens there
    r = run(campaign_cmd("--config", campaign_yaml(tmp_path), "--output", tmp_path / "out",
                         "--scheduler", f"tcp://127.0.0.1:{port}"), timeout=300)
    assert r.returncode == 2
    # the wait is the campaign's own bound, said in the message (how long start-up takes is the machine's)
    assert (f"--scheduler tcp://127.0.0.1:{port}: cannot reach it within {tool.CONNECT_TIMEOUT_S:.0f} s"
            in r.stderr and "Traceback" not in r.stderr)


def _wait_for_cluster(address, port, workers):
    """The scheduler listens and has ``workers`` workers (a loaded machine starts them slowly)."""
    def listening():
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0
    wait_for(listening, 300, f"the scheduler to listen on port {port}")
    from distributed import Client
    with Client(address, timeout="300s") as client:
        client.wait_for_workers(workers, timeout=300)


def test_a_worker_killed_mid_campaign_loses_and_duplicates_no_member(tmp_path):
    cfg = campaign_yaml(tmp_path, runs=40, duration=2.0, chunk_size=2)
    ref = tmp_path / "ref"
    assert tool.main(["--config", str(cfg), "--output", str(ref), "--workers", "0", "--no-progress"]) == 0
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                       "--port", str(port), "--dashboard-address", ":0", "--no-show"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard"], cwd=REPO, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        _wait_for_cluster(address, port, 2)
        out = tmp_path / "out"
        camp = subprocess.Popen(campaign_cmd("--config", cfg, "--output", out, "--scheduler", address), cwd=REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: len(_chunks(out)) >= 2 if out.exists() else False, 120, "the first chunks")
        victim = procs[1]
        os.killpg(victim.pid, signal.SIGKILL)             # a worker we started, mid-campaign
        victim.wait(10)
        try:
            stdout, stderr = camp.communicate(timeout=300)
        finally:
            if camp.poll() is None:
                camp.kill()
        assert camp.returncode == 0, stderr
        members = _members(out)
        assert members == list(range(40))                 # none lost, none twice
        got = pq.read_table(out / "members.parquet").drop(["member"]).to_pylist()
        want = pq.read_table(ref / "members.parquet").drop(["member"]).to_pylist()
        assert json.dumps(got) == json.dumps(want)        # NaN written alike on both sides
    finally:
        for p in procs:                                   # the scheduler and workers this test started
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)


def test_ctrl_c_exits_130_with_the_results_so_far_readable_and_resume_finishes(tmp_path):
    cfg = campaign_yaml(tmp_path, runs=60, duration=2.0, chunk_size=2)
    out = tmp_path / "out"
    camp = subprocess.Popen(campaign_cmd("--config", cfg, "--output", out, "--workers", 1), cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: out.exists() and len(_chunks(out)) >= 2, 120, "the first chunks")
        camp.send_signal(signal.SIGINT)
        stdout, stderr = camp.communicate(timeout=60)
    finally:
        if camp.poll() is None:
            camp.kill()
    assert camp.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr
    done = _members(out)
    assert 0 < len(done) < 60 and done == sorted(set(done))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["completed"] == len(done)
    assert tool.main(["--config", str(cfg), "--output", str(out), "--workers", "0", "--no-progress", "--resume"]) == 0
    assert _members(out) == list(range(60))
