#!/usr/bin/env python3
"""grin under mpiexec against the plain run (docs/mpi.md): every output file bitwise equal, and
summary.json equal but for the fields that describe the run rather than its result (timings,
threads, processes, memory). Also the faults: a bad input on one process, an exception on one,
a killed process: non-zero exit, a message naming the process, and no output left behind.

  mpi_runs.py GRIN MPIEXEC WORK same RANKS THREADS -- COMMAND ARGS...   (render or trace)
  mpi_runs.py GRIN MPIEXEC WORK bad-input SCENE BAD_SCENE
  mpi_runs.py GRIN MPIEXEC WORK exception SCENE
  mpi_runs.py GRIN MPIEXEC WORK killed SCENE
  mpi_runs.py GRIN MPIEXEC WORK refused SCENE   (a grin built without MPI, under mpiexec -n 2)

In COMMAND ARGS, the word OUT stands for the output (a folder for render, a file for trace).
"""
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

# Fields of summary.json that describe how the run went, not what it computed.
RUN_FIELDS = {"seconds", "photons_per_second", "peak_memory_MB", "threads", "processes",
              "render_seconds", "build_seconds"}


def launcher(mpiexec, ranks):
    # --bind-to none: OpenMPI binds each process to one core by default, which leaves its
    # TBB threads one core to share.
    cmd = [mpiexec, "-n", str(ranks), "--oversubscribe", "--bind-to", "none"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


def strip(j, out):
    """The summary without the run's fields, the output folder's name replaced by OUT."""
    if isinstance(j, dict):
        return {k: strip(v, out) for k, v in j.items() if k not in RUN_FIELDS}
    if isinstance(j, list):
        return [strip(v, out) for v in j]
    if isinstance(j, str):
        return j.replace(out, "OUT")
    return j


def files_under(path):
    if os.path.isfile(path):
        return {"": path}
    out = {}
    for root, _, names in os.walk(path):
        for n in names:
            full = os.path.join(root, n)
            out[os.path.relpath(full, path)] = full
    return out


def cpu_seconds(pid):
    """User and system CPU time of a running process, from /proc."""
    try:
        fields = open("/proc/%d/stat" % pid).read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def run(cmd, **kw):
    print("+ " + " ".join(cmd), flush=True)
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def same(grin, mpiexec, work, ranks, threads, args):
    kind = args[0]
    # Outputs of trace are a file (its PNG beside); of render a folder.
    def out_of(tag):
        if kind == "trace":
            ext = next(a for a in args if a.startswith("OUT")).replace("OUT", "") or ".vtp"
            d = os.path.join(work, tag)
            return d, os.path.join(d, "paths" + ext)
        return os.path.join(work, tag), os.path.join(work, tag)

    def go(tag, prefix, t):
        d, out = out_of(tag)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d, exist_ok=True) if kind == "trace" else None
        cmd = prefix + [grin] + [out if a.startswith("OUT") else a for a in args] + ["--threads", str(t), "-q"]
        r = run(cmd)
        if r.returncode != 0:
            fail("exit %d\n%s%s" % (r.returncode, r.stdout, r.stderr))
        return d

    plain = go("plain", [], 1)
    mpi = go("mpi%d_t%d" % (ranks, threads), launcher(mpiexec, ranks), threads)
    a, b = files_under(plain), files_under(mpi)
    pieced = any(x.endswith(".pvtp") for x in args)
    if pieced:
        # A plain run writes one piece; under mpiexec one per process: the summary file and the
        # pieces are compared by tests/python/test_mpi_cli.py (read back with VTK).
        a = {k: v for k, v in a.items() if not k.endswith(".vtp") and not k.endswith(".pvtp")}
        pieces = sorted(k for k in b if k.endswith(".vtp"))
        if len(pieces) != ranks:
            fail("%d pieces for %d processes: %s" % (len(pieces), ranks, pieces))
        b = {k: v for k, v in b.items() if not k.endswith(".vtp") and not k.endswith(".pvtp")}
    if sorted(a) != sorted(b):
        fail("different files: %s against %s" % (sorted(a), sorted(b)))
    for name in sorted(a):
        if name.endswith("summary.json"):
            ja, jb = (strip(json.load(open(p)), d) for p, d in ((a[name], plain), (b[name], mpi)))
            if ja != jb:
                fail("%s differs (beyond timings):\n%s\n%s" % (name, json.dumps(ja)[:2000], json.dumps(jb)[:2000]))
            ranks_in = json.load(open(b[name]))["processes"]["ranks"]
            if ranks_in != ranks:
                fail("summary.json says %s processes, not %d" % (ranks_in, ranks))
        else:
            if open(a[name], "rb").read() != open(b[name], "rb").read():
                fail("%s is not bitwise equal to the plain run's" % name)
    print("bitwise equal: %d files (%s), %d processes x %d threads against 1 x 1" %
          (len(a), ", ".join(sorted(a)), ranks, threads))


def expect_clean_failure(r, out, words):
    if r.returncode == 0:
        fail("the run succeeded:\n" + r.stdout + r.stderr)
    for w in words:
        if w not in r.stderr:
            fail("no %r in the message:\n%s" % (w, r.stderr))
    if os.path.exists(out):
        fail("outputs left behind: %s (the folder %s itself)" % (sorted(files_under(out)), out))
    print("failed as it should (exit %d): %s" % (r.returncode, r.stderr.strip().splitlines()[0]))


def bad_input(grin, mpiexec, work, scene, bad):
    out = os.path.join(work, "bad_input")
    shutil.rmtree(out, ignore_errors=True)
    # MPMD: rank 0 reads the good scene, rank 1 the bad one.
    root = launcher(mpiexec, 1)
    cmd = root + [grin, "render", scene, "-o", out, "--photons", "2000", "-q", ":", "-n", "1",
                  grin, "render", bad, "-o", out, "--photons", "2000", "-q"]
    r = run(cmd, timeout=120)
    expect_clean_failure(r, out, ["process 1 of 2", os.path.basename(bad)])
    # A scene that differs between processes (each valid alone) is refused too.
    other = os.path.join(work, "other_seed.json")
    j = json.load(open(scene))
    j["seed"] = 12345
    json.dump(j, open(other, "w"))
    cmd = root + [grin, "render", scene, "-o", out, "--photons", "2000", "-q", ":", "-n", "1",
                  grin, "render", other, "-o", out, "--photons", "2000", "-q"]
    r = run(cmd, timeout=120)
    expect_clean_failure(r, out, ["process 1 of 2", "not the same"])


def exception(grin, mpiexec, work, scene):
    out = os.path.join(work, "exception")
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, GRIN_TEST_FAULT_PROCESS="1")
    cmd = launcher(mpiexec, 3) + [grin, "render", scene, "-o", out, "--photons", "20000", "-q"]
    r = run(cmd, timeout=120, env=env)
    expect_clean_failure(r, out, ["process 1 of 3", "injected fault"])


def killed(grin, mpiexec, work, scene):
    out = os.path.join(work, "killed")
    shutil.rmtree(out, ignore_errors=True)
    cmd = launcher(mpiexec, 2) + [grin, "render", scene, "-o", out, "--photons", "100000000",
                                  "--threads", "1", "-q"]
    print("+ " + " ".join(cmd), flush=True)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Wait until both processes are at work: a second of CPU each (loading takes less). The
    # outputs are checked before the work but made only when written, so nothing exists yet.
    ranks = {}
    for _ in range(1200):
        for pid in subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True,
                                  text=True).stdout.split():
            try:
                env = open("/proc/%s/environ" % pid, "rb").read().split(b"\0")
            except OSError:
                continue
            for rank in (0, 1):
                if b"OMPI_COMM_WORLD_RANK=%d" % rank in env:
                    ranks[rank] = int(pid)
        if len(ranks) == 2 and all(cpu_seconds(pid) >= 1.0 for pid in ranks.values()):
            break
        if p.poll() is not None:
            break
        time.sleep(0.05)
    else:
        p.kill()
        fail("the processes never started their work (ranks found: %s)" % ranks)
    if p.poll() is not None or len(ranks) != 2:
        fail("the run ended before a process could be killed:\n" + p.communicate()[1])
    if os.path.exists(out):
        p.kill()
        fail("outputs made during the work: %s" % sorted(files_under(out)))
    rank1 = ranks[1]
    os.kill(rank1, signal.SIGKILL)
    try:
        so, se = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        fail("the run did not stop after a process was killed")
    r = subprocess.CompletedProcess(cmd, p.returncode, so, se)
    expect_clean_failure(r, out, [])


def refused(grin, mpiexec, work, scene):
    """A grin without MPI started as 2 processes: each would run the whole job into the same
    files, so it must refuse (rank 0 says why, once), exit non-zero and write nothing; as one
    process under mpiexec it runs as usual."""
    out = os.path.join(work, "refused")
    shutil.rmtree(out, ignore_errors=True)
    cmd = launcher(mpiexec, 2) + [grin, "render", scene, "-o", out, "--photons", "2000", "-q"]
    r = run(cmd, timeout=120)
    expect_clean_failure(r, out, ["built without MPI", "2 processes"])
    if r.stderr.count("built without MPI") != 1:
        fail("the message should come once (from rank 0):\n" + r.stderr)
    r = run(launcher(mpiexec, 1) + [grin, "render", scene, "-o", out, "--photons", "2000", "-q"], timeout=120)
    if r.returncode != 0 or not os.path.isfile(os.path.join(out, "summary.json")):
        fail("one process under mpiexec did not run:\n" + r.stdout + r.stderr)
    if json.load(open(os.path.join(out, "summary.json")))["processes"]["ranks"] != 1:
        fail("summary.json does not say 1 process")
    print("one process under mpiexec ran as usual")


def main():
    grin, mpiexec, work, what = sys.argv[1:5]
    os.makedirs(work, exist_ok=True)
    rest = sys.argv[5:]
    if what == "same":
        ranks, threads = int(rest[0]), int(rest[1])
        # A folder per test: tests of one scene with other options may run at once (ctest -j).
        options = hashlib.sha1(" ".join(rest[5:]).encode()).hexdigest()[:8]
        tag = "%s_%s_%s_n%d_t%d" % (rest[3], os.path.basename(rest[4]).split(".")[0], options, ranks, threads)
        same(grin, mpiexec, os.path.join(work, tag + ("_pvtp" if any(a.endswith(".pvtp") for a in rest) else "")),
             ranks, threads, rest[3:])
    elif what == "bad-input":
        bad_input(grin, mpiexec, work, rest[0], rest[1])
    elif what == "exception":
        exception(grin, mpiexec, work, rest[0])
    elif what == "killed":
        killed(grin, mpiexec, work, rest[0])
    elif what == "refused":
        refused(grin, mpiexec, work, rest[0])
    else:
        fail("unknown check " + what)


if __name__ == "__main__":
    main()
