"""A private single-node SLURM cluster for tests: munged, slurmctld and slurmd of its own.

Everything lives in one temporary directory: the munge key and socket, slurm.conf,
state, spool and logs. Nothing of the machine's own SLURM or munge configuration
(/etc/slurm, /etc/munge, /run/munge) is read or written, the daemons listen on
free ports, so it can run beside a real SLURM or another test's cluster.
It needs root (slurmd runs jobs as their user, munged and slurmd check
ownership) and the Debian packages slurm-wlm and munge (`make test` installs
them when run as root).

    cluster = SlurmCluster()
    cluster.start()            # raises SlurmStartError with the daemons' logs
    subprocess.run([...], env=cluster.env())   # SLURM_CONF and PATH for clients
    cluster.stop()             # cancels jobs, stops the three daemons by pid

One shim: snakemake-executor-plugin-slurm-jobstep (0.6.1) starts every job step
with `srun` in an environment stripped of all SLURM_* variables, SLURM_CONF
included; on a real cluster srun then finds /etc/slurm/slurm.conf (or the
configless cache). Here it would find nothing, so the cluster's bin/ directory,
put first on PATH, holds an `srun` that sets SLURM_CONF back and execs the real
srun.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scancel", "sinfo", "srun", "scontrol")


class SlurmStartError(RuntimeError):
    pass


def why_unavailable() -> str | None:
    """Why a private cluster cannot be started here, or None when it can."""
    if os.name != "posix" or not hasattr(os, "geteuid"):
        return "SLURM needs a POSIX system"
    missing = [exe for exe in DAEMONS + CLIENTS if shutil.which(exe, path=_sbin_path()) is None]
    if missing:
        return (
            f"SLURM/munge not installed ({', '.join(missing)} not found); as root: "
            "apt-get install slurm-wlm munge (make test does this)"
        )
    if os.geteuid() != 0:
        return "not root: a private SLURM cluster (munged, slurmctld, slurmd) needs root"
    return None


def _sbin_path() -> str:
    return os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/sbin"])


def _which(exe: str) -> str:
    path = shutil.which(exe, path=_sbin_path())
    if path is None:
        raise SlurmStartError(f"{exe} not found")
    return path


def _free_ports(n: int) -> list[int]:
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


def _die_with_parent():
    """preexec_fn: the daemon gets SIGTERM if the test process dies without stopping it."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def node_hardware() -> dict:
    """The machine as slurmd sees it (`slurmd -C`): CPUs, sockets, cores, threads, RealMemory."""
    hw = {}
    try:
        out = subprocess.run([_which("slurmd"), "-C"], capture_output=True, text=True, timeout=30).stdout
        first = out.splitlines()[0] if out else ""
        for item in first.split():
            if "=" in item:
                k, v = item.split("=", 1)
                if k != "NodeName":
                    hw[k] = v
    except (subprocess.SubprocessError, OSError, SlurmStartError):
        pass
    if "CPUs" not in hw or "RealMemory" not in hw:
        mem_kb = next(
            int(line.split()[1])
            for line in Path("/proc/meminfo").read_text().splitlines()
            if line.startswith("MemTotal:")
        )
        hw = {"CPUs": str(os.cpu_count() or 1), "RealMemory": str(mem_kb // 1024)}
    return hw


class SlurmCluster:
    def __init__(self, root: Path | None = None, partition: str = "meshtrack"):
        # Not under pytest's tmp_path: munged wants every directory above its
        # socket searchable by all, pytest makes its directories 0700.
        self.root = Path(root) if root else Path(tempfile.mkdtemp(prefix="meshtrack-slurm-", dir="/tmp"))
        self.root.mkdir(parents=True, exist_ok=True)
        os.chmod(self.root, 0o755)
        self.partition = partition
        self.host = socket.gethostname().split(".")[0]
        self.node = self.host
        self.hardware = node_hardware()
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, Path] = {}
        self.conf = self.root / "slurm.conf"
        self.bin = self.root / "bin"
        self.munge_socket = self.root / "munge" / "munge.socket"

    # ------------------------------------------------------------ facts
    @property
    def cpus(self) -> int:
        return int(self.hardware["CPUs"])

    @property
    def memory_mb(self) -> int:
        return int(self.hardware["RealMemory"])

    def env(self, base: dict | None = None) -> dict:
        """An environment for SLURM clients (and snakemake) talking to this cluster."""
        env = dict(os.environ if base is None else base)
        env["SLURM_CONF"] = str(self.conf)
        env["PATH"] = os.pathsep.join([str(self.bin), env.get("PATH", ""), "/usr/sbin"])
        for var in ("SLURM_JOB_ID", "SLURM_JOBID"):  # never look like running inside a job
            env.pop(var, None)
        return env

    # ------------------------------------------------------------ start
    def start(self, timeout: float = 90.0) -> SlurmCluster:
        try:
            self._start_munge(timeout)
            self._write_conf()
            self._start_slurm(timeout)
        except Exception as exc:
            msg = f"{exc}\n{self.logs_tail()}"
            self.stop()
            raise SlurmStartError(msg) from None
        return self

    def _spawn(self, name: str, cmd: list[str]) -> subprocess.Popen:
        log = self.root / "log" / f"{name}.out"
        log.parent.mkdir(exist_ok=True)
        self._logs[name] = log
        with open(log, "wb") as fh:
            proc = subprocess.Popen(
                cmd,
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=self.env(),
                cwd=self.root,
                preexec_fn=_die_with_parent,
            )
        self.procs[name] = proc
        return proc

    def _wait(self, what: str, ok, timeout: float, proc: subprocess.Popen | None = None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if ok():
                return
            if proc is not None and proc.poll() is not None:
                raise SlurmStartError(f"{what}: the daemon exited with {proc.returncode}")
            time.sleep(0.25)
        raise SlurmStartError(f"{what}: not ready after {timeout:.0f} s")

    def _start_munge(self, timeout):
        d = self.munge_socket.parent
        d.mkdir(exist_ok=True)
        os.chmod(d, 0o755)
        key = d / "munge.key"
        key.write_bytes(os.urandom(1024))
        os.chmod(key, 0o600)
        proc = self._spawn(
            "munged",
            [
                _which("munged"),
                "--foreground",
                f"--key-file={key}",
                f"--socket={self.munge_socket}",
                f"--pid-file={d / 'munged.pid'}",
                f"--seed-file={d / 'munged.seed'}",
                f"--log-file={d / 'munged.log'}",
            ],
        )
        munge, unmunge = shutil.which("munge"), shutil.which("unmunge")

        def ready():
            if not self.munge_socket.exists():
                return False
            if not (munge and unmunge):
                return True
            cred = subprocess.run([munge, "-n", "-S", str(self.munge_socket)], capture_output=True)
            return (
                cred.returncode == 0
                and subprocess.run(
                    [unmunge, "-S", str(self.munge_socket)], input=cred.stdout, capture_output=True
                ).returncode
                == 0
            )

        self._wait("munged", ready, timeout, proc)

    def _write_conf(self):
        ctld_port, node_port = _free_ports(2)
        for sub in ("state", "spool", "log"):
            (self.root / sub).mkdir(exist_ok=True)
        (self.root / "spool" / self.node).mkdir(exist_ok=True)
        hw = " ".join(f"{k}={v}" for k, v in self.hardware.items())
        r = self.root
        self.conf.write_text(f"""\
# A private single-node test cluster (tests/slurm_cluster.py): no systemd, no
# cgroups, no accounting database.
ClusterName=meshtrack-test
SlurmctldHost={self.host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={node_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.munge_socket}
StateSaveLocation={r}/state
SlurmdSpoolDir={r}/spool/%n
SlurmctldPidFile={r}/slurmctld.pid
SlurmdPidFile={r}/slurmd-%n.pid
SlurmctldLogFile={r}/log/slurmctld.log
SlurmdLogFile={r}/log/slurmd-%n.log
PlugStackConfig={r}/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
# squeue (the profile's status command) knows a job this long after it ended.
MinJobAge=600
SlurmdTimeout=120
NodeName={self.node} NodeAddr=127.0.0.1 {hw} State=UNKNOWN
PartitionName={self.partition} Nodes={self.node} Default=YES MaxTime=INFINITE State=UP
""")
        (r / "plugstack.conf").write_text("")
        self.bin.mkdir(exist_ok=True)
        srun = self.bin / "srun"
        srun.write_text(
            f"#!/bin/sh\n# See tests/slurm_cluster.py: the jobstep plugin strips SLURM_CONF.\n"
            f'SLURM_CONF="{self.conf}" exec "{_which("srun")}" "$@"\n'
        )
        os.chmod(srun, 0o755)

    def _start_slurm(self, timeout):
        ctld = self._spawn("slurmctld", [_which("slurmctld"), "-D", "-i", "-f", str(self.conf)])
        self._wait("slurmctld", lambda: self._client("sinfo", "-h").returncode == 0, timeout, ctld)
        slurmd = self._spawn("slurmd", [_which("slurmd"), "-D", "-N", self.node, "-f", str(self.conf)])
        self._wait("slurmd", lambda: self.node_state() in {"idle", "mixed", "allocated"}, timeout, slurmd)

    # ------------------------------------------------------------ queries
    def _client(self, exe: str, *args: str, timeout: float = 30) -> subprocess.CompletedProcess:
        return subprocess.run([_which(exe), *args], capture_output=True, text=True, env=self.env(), timeout=timeout)

    def node_state(self) -> str:
        out = self._client("sinfo", "-h", "-N", "-n", self.node, "-o", "%T").stdout.strip()
        return out.rstrip("*~#!%$@^-").lower()

    def jobs(self) -> dict[str, dict]:
        """Every job slurmctld still knows (MinJobAge): id -> state, name, comment."""
        out = self._client("squeue", "--states=all", "-h", "-o", "%i|%T|%j|%k").stdout
        jobs = {}
        for line in out.splitlines():
            jid, state, name, comment = (line.split("|", 3) + ["", "", ""])[:4]
            jobs[jid.strip()] = {"state": state.strip(), "name": name.strip(), "comment": comment.strip()}
        return jobs

    def logs_tail(self, n: int = 25) -> str:
        parts = []
        for name, path in list(self._logs.items()) + [("slurmctld.log", self.root / "log/slurmctld.log")]:
            if path.is_file():
                lines = path.read_text(errors="replace").splitlines()[-n:]
                parts.append(f"--- {name} ({path})\n" + "\n".join(lines))
        return "\n".join(parts)

    # ------------------------------------------------------------ stop
    def stop(self, keep: bool | None = None) -> None:
        """Cancel the cluster's jobs, stop slurmd, slurmctld and munged (by pid), remove the directory."""
        ctld = self.procs.get("slurmctld")
        if ctld is not None and ctld.poll() is None:
            try:
                active = [
                    j
                    for j, v in self.jobs().items()
                    if v["state"] in {"PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "SUSPENDED"}
                ]
                if active:
                    self._client("scancel", *active)
                    end = time.monotonic() + 20
                    while time.monotonic() < end and any(
                        self.jobs().get(j, {}).get("state") in {"RUNNING", "COMPLETING", "CONFIGURING"} for j in active
                    ):
                        time.sleep(0.5)
            except (subprocess.SubprocessError, OSError):
                pass
        for name in ("slurmd", "slurmctld", "munged"):
            proc = self.procs.pop(name, None)
            if proc is None or proc.poll() is not None:
                continue
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        if keep is None:
            keep = os.environ.get("MESHTRACK_KEEP_SLURM") == "1"
        if not keep:
            shutil.rmtree(self.root, ignore_errors=True)

    @property
    def running(self) -> bool:
        return bool(self.procs) and all(p.poll() is None for p in self.procs.values())

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
