"""lcsim's Ray driver: a seed matrix's tasks on a Ray cluster, results streamed back.

Started by `lcsim report|regress --engine ray --address ADDR` (src/cli/ray.rs), which embeds
this file and runs it with the venv's Python. It is also usable on its own:

    python ray/lcsim_ray.py --address HOST:6379 --tasks tasks.json

where tasks.json is `{"lcsim": PATH, "workers": W, "tasks": [[job, ...], ...]}`: each task
is a list of stateless jobs (`{"seed", "controller", "duration_s", "params"}`, see
src/cli/batch.rs). Each Ray task reserves W CPUs on some node and runs `PATH batch
--workers W` there as a subprocess: lcsim's own worker pool on that node's cores. PATH must
exist on every node (the same image, or a shared filesystem); with `"ship": true` the
binary is uploaded instead, through Ray's runtime_env `working_dir`.

Output: one JSON line per finished run on stdout (and nothing else there) (a `record::SeedRun`, as lcsim's local
engine builds it), each (seed, controller) at most once, whatever Ray retried. A task's
lines arrive when the task has finished, so a task lost with its node (raylet killed) is
re-run whole by Ray (`max_retries`) and none of its partial work is ever counted.

Cancelling: SIGTERM, SIGINT or stdin closing (lcsim gone) cancels every unfinished task
with `ray.cancel(force=True)`, which kills the tasks' worker processes; each `lcsim batch`
dies with its worker (PR_SET_PDEATHSIG) and its SUMO workers after their current run.

Exit codes: 0 all tasks done, 1 a task failed for good, 3 Ray is not installed, 4 the
cluster cannot be reached or cannot run a task of this size.
"""

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

EXIT_FAILED = 1
EXIT_NO_RAY = 3
EXIT_NO_CLUSTER = 4


def say(message):
    print(f"lcsim-ray: {message}", file=sys.stderr, flush=True)


class TaskLog:
    """Optional log of task starts and ends (env LCSIM_RAY_LOG: a path every node can write,
    as on one machine or a shared filesystem); what the fault test reads."""

    def __init__(self, path):
        self.path = path

    def write(self, line):
        if self.path:
            with open(self.path, "a", encoding="utf-8") as f:
                f.write(line + "\n")


def run_batch(lcsim, workers, jobs_json, index, log_path):
    """The body of one Ray task: `lcsim batch` on this node; its output lines."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    TaskLog(log_path).write(f"start task {index} node {node} pid {os.getpid()}")
    if not os.path.isabs(lcsim):
        # Shipped in the runtime_env's working_dir, which is this worker's cwd.
        lcsim = os.path.join(os.getcwd(), lcsim)
    proc = subprocess.run(
        [lcsim, "batch", "--workers", str(workers)],
        input=jobs_json.encode(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        check=False,
    )
    if proc.returncode == 2:
        # The user's mistake (a job lcsim refuses): the same on every retry, so reported
        # as a value, not retried.
        return {"node": node, "usage": proc.stderr.decode(errors="replace")[-2000:]}
    if proc.returncode != 0:
        # Anything else (killed, out of memory, a broken node) may pass on another try:
        # an exception, which Ray retries (retry_exceptions).
        raise RuntimeError(
            f"lcsim batch exited with {proc.returncode} on node {node}: "
            + proc.stderr.decode(errors="replace")[-2000:]
        )
    TaskLog(log_path).write(f"end task {index} node {node}")
    return {"node": node, "lines": proc.stdout.decode().splitlines()}


def reachable(address):
    """A quick TCP check of HOST:PORT, so a wrong address fails in seconds, not after
    Ray's reconnection timeout. `auto` and URLs are left to Ray."""
    if address == "auto" or "://" in address or ":" not in address:
        return None
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=5):
            return None
    except (OSError, ValueError) as e:
        return str(e)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--address", required=True, help="the cluster: HOST:PORT of its GCS, or auto")
    ap.add_argument("--tasks", required=True, help="the tasks (JSON, see above)")
    ap.add_argument("--max-retries", type=int, default=4, help="Ray's retries of a lost task")
    args = ap.parse_args()

    # The runs go to lcsim on the original stdout; Ray prints its own messages (a node
    # lost, a task retried) on stdout too, so everything else printed goes to stderr.
    results = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)

    try:
        import ray
    except ImportError as e:
        say(f"Ray is not installed for {sys.executable} ({e}): run `make setup`")
        return EXIT_NO_RAY
    with open(args.tasks, encoding="utf-8") as f:
        spec = json.load(f)
    lcsim, workers, tasks = spec["lcsim"], int(spec["workers"]), spec["tasks"]
    log_path = os.environ.get("LCSIM_RAY_LOG") or None
    log = TaskLog(log_path)

    problem = reachable(args.address)
    if problem:
        say(f"cannot reach the Ray cluster at {args.address}: {problem}")
        return EXIT_NO_CLUSTER
    runtime_env = {"env_vars": {"RAY_USAGE_STATS_ENABLED": "0"}}
    shipped = None
    if spec.get("ship"):
        # Upload the binary with the job: Ray copies the working_dir to every node that
        # runs one of its tasks and starts the task there.
        shipped = tempfile.mkdtemp(prefix="lcsim-ray-ship-")
        shutil.copy2(lcsim, os.path.join(shipped, "lcsim"))
        runtime_env["working_dir"] = shipped
        lcsim = "lcsim"
    try:
        ray.init(
            address=args.address,
            logging_level="ERROR",
            log_to_driver=False,
            runtime_env=runtime_env,
        )
    except Exception as e:  # Ray raises several types for an unusable address
        say(f"cannot connect to the Ray cluster at {args.address}: {e}")
        return EXIT_NO_CLUSTER
    finally:
        if shipped:
            shutil.rmtree(shipped, ignore_errors=True)

    def node_names():
        return {
            n["NodeID"]: f"{n['NodeManagerAddress']}:{n['NodeManagerPort']}"
            for n in ray.nodes()
        }

    largest = max(
        (n["Resources"].get("CPU", 0) for n in ray.nodes() if n.get("Alive")), default=0
    )
    if largest < workers:
        say(
            f"no node of the cluster at {args.address} has {workers} CPUs (the largest has "
            f"{largest:g}): give --workers {int(largest) or 1} or fewer"
        )
        return EXIT_NO_CLUSTER

    remote = ray.remote(
        num_cpus=workers,
        max_retries=args.max_retries,
        retry_exceptions=True,
    )(run_batch)
    pending = {
        remote.remote(lcsim, workers, json.dumps(jobs), i, log_path): i
        for i, jobs in enumerate(tasks)
    }

    stopping = threading.Event()

    def cancel_and_exit(why, code=130):
        if stopping.is_set():
            return
        stopping.set()
        say(f"{why}: cancelling {len(pending)} Ray tasks")
        for ref in list(pending):
            try:
                ray.cancel(ref, force=True)
            except Exception:  # already finished or lost: nothing to cancel
                pass
        log.write(f"cancelled {len(pending)}")
        # Let the cancellations reach the workers before the driver (and so the job) ends;
        # Ray also ends a finished job's workers, which catches any that were missed.
        time.sleep(1.0)
        os._exit(code)

    signal.signal(signal.SIGTERM, lambda *_: cancel_and_exit("SIGTERM"))
    signal.signal(signal.SIGINT, lambda *_: cancel_and_exit("interrupted"))

    def watch_stdin():
        # lcsim holds our stdin open for as long as it wants the results.
        # os.read, not sys.stdin: a thread blocked in the buffered reader holds its lock
        # and makes the interpreter's shutdown abort.
        try:
            while os.read(0, 65536):
                pass
        except OSError:
            pass
        cancel_and_exit("lcsim has gone")

    threading.Thread(target=watch_stdin, daemon=True).start()

    names = node_names()
    seen = set()
    duplicates = 0
    total = len(tasks)
    while pending:
        # A timeout, so the signal handlers get to run while Ray waits.
        done, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
        for ref in done:
            index = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as e:  # retries exhausted (RayTaskError, WorkerCrashedError...)
                say(f"task {index + 1}/{total} failed for good: {e}")
                cancel_and_exit("a task failed", EXIT_FAILED)
            if "usage" in result:
                say(f"task {index + 1}/{total}: lcsim batch refused its jobs: {result['usage']}")
                cancel_and_exit("a task failed", EXIT_FAILED)
            node = result["node"]
            if node not in names:
                names = node_names()
            out = []
            for line in result["lines"]:
                run = json.loads(line)
                key = (run["seed"], run["controller"])
                if key in seen:
                    duplicates += 1
                    continue
                seen.add(key)
                out.append(line)
            if out:
                results.write("\n".join(out) + "\n")
                results.flush()
            log.write(
                f"done task {index} node {names.get(node, node)} runs {len(result['lines'])}"
            )
    if duplicates:
        say(f"{duplicates} duplicate runs dropped")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # Not sys.exit: the stdin watcher is still blocked in a read, and Ray's own threads
    # need not be joined; the cluster ends this job's workers when the driver is gone.
    os._exit(code)
