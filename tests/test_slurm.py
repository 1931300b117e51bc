"""The smoke table on a real SLURM cluster: a single node on localhost (munged,
slurmctld, slurmd from Debian's slurm-wlm and munge), started and shut down
here. Needs root (to install the packages and run the daemons); skips otherwise."""
import os
import shutil
import socket
import subprocess
import time

import pandas as pd
import pytest

import runs

PKGS = ["slurmctld", "slurmd", "slurm-client", "munge"]

pytestmark = pytest.mark.skipif(os.geteuid() != 0, reason="a local SLURM cluster needs root "
                                "(apt-get install slurm-wlm munge, and the daemons run as root)")


def sh(*cmd, **kw):
    return subprocess.run(list(cmd), capture_output=True, text=True, **kw)


def ensure_packages():
    missing = [p for p in PKGS if "install ok installed" not in sh("dpkg-query", "-W", "-f=${Status}", p).stdout]
    if missing:
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        sh("apt-get", "update", "-qq", env=env)
        r = sh("apt-get", "install", "-y", "-qq", *missing, env=env)
        if r.returncode != 0:
            pytest.skip(f"could not install {missing} from Debian's packages: {r.stderr[-500:]}")


def until(predicate, timeout: float) -> bool:
    """Wait for the daemons to reach a state (up, or gone), at most `timeout` seconds:
    their start-up is outside rollpack, so there is no point to stop them at; the runs
    themselves are never waited for by the clock (slurm_sweep --wait follows the jobs)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.5)
    return True


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    ensure_packages()
    d = tmp_path_factory.mktemp("slurm")
    for sub in ("state", "spool"):
        (d / sub).mkdir()
    host = socket.gethostname()
    conf = d / "slurm.conf"
    conf.write_text(f"""ClusterName=rollpacktest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName={host} NodeAddr=127.0.0.1 CPUs={os.cpu_count()} RealMemory=4000 State=UNKNOWN
PartitionName=rollpack Nodes=ALL Default=YES MaxTime=INFINITE State=UP
""")
    env = dict(os.environ, SLURM_CONF=str(conf))
    started_munge = False
    if sh("munge", "-n").returncode != 0:
        for p in ("/run/munge", "/var/log/munge", "/var/lib/munge"):
            os.makedirs(p, exist_ok=True)
            shutil.chown(p, "munge", "munge")
        r = sh("runuser", "-u", "munge", "--", "/usr/sbin/munged")
        assert r.returncode == 0, r.stderr
        started_munge = True
    assert sh("slurmctld", "-i", env=env).returncode == 0
    assert sh("slurmd", env=env).returncode == 0
    ok = until(lambda: "idle" in sh("sinfo", "-h", "-o", "%T", env=env).stdout, 600)
    assert ok, "the one-node cluster did not come up: " + (d / "slurmctld.log").read_text()[-2000:]
    yield env
    sh("scontrol", "shutdown", env=env)
    until(lambda: not os.path.exists(d / "slurmctld.pid"), 60)
    if started_munge:
        sh("pkill", "-x", "munged")


def test_smoke_table_runs_as_a_job_array_then_aggregates(cluster, tmp_path):
    sweep = tmp_path / "sweep"
    table = os.path.join(runs.ROOT, "params", "smoke.table")
    r = subprocess.run([runs.PY, os.path.join(runs.ROOT, "scripts", "slurm_sweep.py"), table, str(sweep),
                        "--partition", "rollpack", "--time", "01:00:00", "--mem", "1G", "--wait"],
                       capture_output=True, text=True, env=cluster, timeout=1800, cwd=runs.ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "job array" in r.stdout and "aggregation job" in r.stdout
    s = pd.read_csv(sweep / "summary.csv")
    n_rows = sum(1 for ln in open(table) if ln.strip() and not ln.startswith("#")) - 1
    assert len(s) == n_rows == 3
    assert s["converged"].all()
    assert sorted(s["b"]) == [0.0, 0.05, 0.15]
    for f in ("nu_vs_b.png", "K_vs_A.png"):
        assert (sweep / "figures" / f).exists()
    # the logs name the SLURM job that ran each row
    logs = list((sweep / "logs").glob("b=*.log"))
    assert len(logs) == 3 and all("slurm job" in p.read_text() for p in logs)
