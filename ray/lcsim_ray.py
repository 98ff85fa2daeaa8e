"""lcsim's Ray driver: lcsim's stateless jobs as Ray tasks, their results streamed back.

lcsim embeds this file and runs it with the venv's Python (`python -c`, so nothing is
written to disk for it) in one of two modes:

- **matrix** (`lcsim report|regress --engine ray`, src/engine/matrix.rs): the first line
  on stdin is `{"lcsim": PATH, "workers": W, "tasks": [[job, ...], ...]}`, each job a run
  job (`{"request", "keep_trace"}`, src/run/job.rs) of a traffic seed `seed:N`. Every
  task's runs come back on stdout, one JSON line per run (a `record::SeedRun`), each
  (seed, controller) at most once whatever Ray retried; the driver exits when all are in.
- **serve** (`--serve`, the server's sweeps, src/engine/ray.rs): the first line
  is `{"lcsim": PATH, "workers": W}`; the driver answers `{"ready": {...}}` with the
  cluster's size, then takes commands, one JSON line each, for as long as stdin is open:
  `{"submit": ID, "jobs": [run job, ...]}` (src/run/job.rs) and `{"cancel": ID}`; for each
  submitted task it writes one line `{"task": ID, "lines": [...]}` (one `run::JobLine` per
  job), or `{"task": ID, "error": MESSAGE}`, or `{"task": ID, "cancelled": true}`.

It can also be run by hand: `python ray/lcsim_ray.py --address HOST:6379 --tasks FILE`
(matrix mode, the first line read from FILE instead).

Each Ray task reserves W CPUs on some node and runs `PATH batch --workers W` there as a
subprocess: lcsim's own worker pool on that node's cores. PATH must exist on every node
(the same image, or a shared filesystem); with `"ship": true` the binary is uploaded
instead, through Ray's runtime_env `working_dir`. A task's result is taken only when the
whole task has finished, so a task lost with its node (raylet killed) is re-run whole by
Ray (`max_retries`) and none of its partial work is ever counted.

Cancelling: SIGTERM, SIGINT or stdin closing (lcsim gone) cancels every unfinished task
with `ray.cancel(force=True)`, which kills the tasks' worker processes; each `lcsim batch`
dies with its worker (PR_SET_PDEATHSIG) and its SUMO workers after their current run.

Exit codes: 0 done (or stdin closed in serve mode), 1 a task failed for good, 2 a bad
first line, 3 Ray is not installed, 4 the cluster cannot be reached or cannot run a task
of this size.
"""

import argparse
import json
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_NO_RAY = 3
EXIT_NO_CLUSTER = 4

# Tries of a Ray Client (ray://) connection before the driver gives up.
CLIENT_CONNECT_ATTEMPTS = 3


def say(message):
    print(f"lcsim-ray: {message}", file=sys.stderr, flush=True)


class TaskLog:
    """Optional log of task starts and ends (env LCSIM_RAY_LOG: a path every node can write,
    as on one machine or a shared filesystem); what the fault tests read."""

    def __init__(self, path):
        self.path = path

    def write(self, line):
        if self.path:
            with open(self.path, "a", encoding="utf-8") as f:
                f.write(line + "\n")


class Lines:
    """Lines of a file descriptor, read with os.read: a thread blocked in sys.stdin's
    buffered reader holds its lock and makes the interpreter's shutdown abort."""

    def __init__(self, fd):
        self.fd = fd
        self.buffer = b""

    def next(self):
        """The next line (without its newline), or None at end of file."""
        while b"\n" not in self.buffer:
            try:
                chunk = os.read(self.fd, 1 << 20)
            except OSError:
                chunk = b""
            if not chunk:
                if self.buffer:
                    line, self.buffer = self.buffer, b""
                    return line.decode()
                return None
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        return line.decode()


def run_batch(lcsim, workers, jobs_json, index, log_path, runs):
    """The body of one Ray task: `lcsim batch` on this node; its output lines."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    TaskLog(log_path).write(f"start task {index} node {node} pid {os.getpid()}")
    if not os.path.isabs(lcsim):
        # Shipped in the runtime_env's working_dir, which is this worker's cwd.
        lcsim = os.path.join(os.getcwd(), lcsim)
    command = [lcsim, "batch", "--workers", str(workers)] + (["--runs"] if runs else [])
    proc = subprocess.run(
        command,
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
    Ray's reconnection timeout. `auto` and URLs (ray://) are left to Ray."""
    if address == "auto" or "://" in address or ":" not in address:
        return None
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=5):
            return None
    except (OSError, ValueError) as e:
        return str(e)


class Driver:
    """The connection to the cluster and the tasks in flight."""

    def __init__(self, ray, spec, args, log):
        self.ray = ray
        self.lcsim = spec["lcsim"]
        self.workers = int(spec["workers"])
        self.log = log
        self.log_path = log.path
        self.pending = {}  # ObjectRef -> task id
        self.stopping = threading.Event()
        self.remote = ray.remote(
            num_cpus=self.workers,
            max_retries=args.max_retries,
            retry_exceptions=True,
        )(run_batch)

    def submit(self, task_id, jobs, runs):
        ref = self.remote.remote(
            self.lcsim, self.workers, json.dumps(jobs), task_id, self.log_path, runs
        )
        self.pending[ref] = task_id
        return ref

    def cancel(self, refs):
        for ref in refs:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # already finished or lost: nothing to cancel
                pass

    def cancel_and_exit(self, why, code=130):
        if self.stopping.is_set():
            return
        self.stopping.set()
        say(f"{why}: cancelling {len(self.pending)} Ray tasks")
        self.cancel(list(self.pending))
        self.log.write(f"cancelled {len(self.pending)}")
        # Let the cancellations reach the workers before the driver (and so the job) ends;
        # Ray also ends a finished job's workers, which catches any that were missed.
        time.sleep(1.0)
        os._exit(code)

    def node_names(self):
        return {
            n["NodeID"]: f"{n['NodeManagerAddress']}:{n['NodeManagerPort']}"
            for n in self.ray.nodes()
        }

    def wait(self, timeout):
        """Finished tasks: (task id, node name or None, result or exception)."""
        if not self.pending:
            return []
        done, _ = self.ray.wait(list(self.pending), num_returns=1, timeout=timeout)
        out = []
        names = None
        for ref in done:
            task_id = self.pending.pop(ref)
            try:
                result = self.ray.get(ref)
            except Exception as e:  # retries exhausted, cancelled (RayTaskError, ...)
                out.append((task_id, None, e))
                continue
            node = result["node"]
            if names is None:
                names = self.node_names()
            out.append((task_id, names.get(node, node), result))
        return out


def run_matrix(driver, tasks, results):
    """Matrix mode: every task once; each run's line written once."""
    for i, jobs in enumerate(tasks):
        driver.submit(i, jobs, runs=False)
    seen = set()
    duplicates = 0
    total = len(tasks)
    while driver.pending:
        # A timeout, so the signal handlers get to run while Ray waits.
        for index, node, result in driver.wait(1.0):
            if isinstance(result, Exception):
                say(f"task {index + 1}/{total} failed for good: {result}")
                driver.cancel_and_exit("a task failed", EXIT_FAILED)
            if "usage" in result:
                say(f"task {index + 1}/{total}: lcsim batch refused its jobs: {result['usage']}")
                driver.cancel_and_exit("a task failed", EXIT_FAILED)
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
            driver.log.write(f"done task {index} node {node} runs {len(result['lines'])}")
    if duplicates:
        say(f"{duplicates} duplicate runs dropped")
    return 0


def run_service(driver, commands, results, ray):
    """Serve mode: tasks as lcsim submits them, each answered once, until stdin closes."""
    by_id = {}

    def answer(message):
        results.write(json.dumps(message) + "\n")
        results.flush()

    while True:
        # Take every command waiting; block briefly only when nothing is in flight.
        try:
            while True:
                command = commands.get(timeout=0.0 if driver.pending else 1.0)
                if command is None:
                    driver.cancel_and_exit("lcsim has gone", 0)
                if "submit" in command:
                    task_id = command["submit"]
                    by_id[task_id] = driver.submit(task_id, command["jobs"], runs=True)
                elif "cancel" in command:
                    ref = by_id.get(command["cancel"])
                    if ref is not None:
                        driver.cancel([ref])
                        driver.log.write(f"cancel task {command['cancel']}")
        except queue.Empty:
            pass
        for task_id, node, result in driver.wait(0.2):
            by_id.pop(task_id, None)
            if isinstance(result, ray.exceptions.TaskCancelledError):
                answer({"task": task_id, "cancelled": True})
            elif isinstance(result, Exception):
                answer({"task": task_id, "error": f"the Ray task failed for good: {result}"})
            elif "usage" in result:
                answer({"task": task_id, "error": f"lcsim batch refused: {result['usage']}"})
            else:
                answer({"task": task_id, "node": node, "lines": result["lines"]})
                driver.log.write(
                    f"done task {task_id} node {node} runs {len(result['lines'])}"
                )


def main():
    # Run as `python -c`, the first entry of sys.path is the current directory, where a
    # folder named `ray` (lcsim's own checkout has one) would shadow the real package.
    if sys.path and sys.path[0] in ("", os.getcwd()):
        sys.path.pop(0)
    doc = (__doc__ or "lcsim's Ray driver").splitlines()[0]
    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--address", required=True, help="the cluster: HOST:PORT of its GCS, ray://HOST:PORT or auto")
    ap.add_argument("--tasks", help="read the first line from this file instead of stdin")
    ap.add_argument("--serve", action="store_true", help="serve mode (see above)")
    ap.add_argument("--max-retries", type=int, default=4, help="Ray's retries of a lost task")
    args = ap.parse_args()

    # The answers go to lcsim on the original stdout; Ray prints its own messages (a node
    # lost, a task retried) on stdout too, so everything else printed goes to stderr.
    results = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)

    stdin = Lines(0)
    if args.tasks:
        with open(args.tasks, encoding="utf-8") as f:
            first = f.readline()
    else:
        first = stdin.next()
    try:
        spec = json.loads(first or "")
        int(spec["workers"]), spec["lcsim"]
    except (ValueError, KeyError, TypeError) as e:
        say(f"the first line must be the JSON spec (lcsim, workers, ...): {e}")
        return EXIT_USAGE

    try:
        import ray
    except ImportError as e:
        say(f"Ray is not installed for {sys.executable} ({e}): run `make setup`")
        return EXIT_NO_RAY
    log = TaskLog(os.environ.get("LCSIM_RAY_LOG") or None)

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
        shutil.copy2(spec["lcsim"], os.path.join(shipped, "lcsim"))
        runtime_env["working_dir"] = shipped
        spec["lcsim"] = "lcsim"
    # Through Ray Client (ray://) the head starts a server process per connection, and
    # that start can fail once and succeed on the next try ("Starting Ray client server
    # failed", seen in CI), so a ray:// connection is tried a few times; any other
    # address fails at once (the TCP check above has already found it listening).
    attempts = CLIENT_CONNECT_ATTEMPTS if args.address.startswith("ray://") else 1
    try:
        for attempt in range(1, attempts + 1):
            try:
                ray.init(
                    address=args.address,
                    logging_level="ERROR",
                    log_to_driver=False,
                    runtime_env=runtime_env,
                )
                break
            except Exception as e:  # Ray raises several types for an unusable address
                if attempt == attempts:
                    say(f"cannot connect to the Ray cluster at {args.address}: {e}")
                    return EXIT_NO_CLUSTER
                say(f"connecting to {args.address} failed (try {attempt} of {attempts}): {e}")
                time.sleep(2.0 * attempt)
    finally:
        if shipped:
            shutil.rmtree(shipped, ignore_errors=True)

    driver = Driver(ray, spec, args, log)
    alive = [n for n in ray.nodes() if n.get("Alive")]
    largest = max((n["Resources"].get("CPU", 0) for n in alive), default=0)
    if largest < driver.workers:
        say(
            f"no node of the cluster at {args.address} has {driver.workers} CPUs (the "
            f"largest has {largest:g}): give {int(largest) or 1} workers per task or fewer"
        )
        return EXIT_NO_CLUSTER

    signal.signal(signal.SIGTERM, lambda *_: driver.cancel_and_exit("SIGTERM"))
    signal.signal(signal.SIGINT, lambda *_: driver.cancel_and_exit("interrupted"))

    commands = queue.Queue()

    def read_stdin():
        # lcsim holds our stdin open for as long as it wants the results; in serve mode
        # its lines are commands.
        while True:
            line = stdin.next()
            if line is None:
                break
            if args.serve and line.strip():
                try:
                    commands.put(json.loads(line))
                except ValueError:
                    say(f"ignoring a command that is not JSON: {line[:200]}")
        if args.serve:
            commands.put(None)
        else:
            driver.cancel_and_exit("lcsim has gone")

    threading.Thread(target=read_stdin, daemon=True).start()

    if args.serve:
        cpus = sum(n["Resources"].get("CPU", 0) for n in alive)
        results.write(
            json.dumps({"ready": {"nodes": len(alive), "cpus": cpus, "largest": largest}}) + "\n"
        )
        results.flush()
        return run_service(driver, commands, results, ray)
    return run_matrix(driver, spec["tasks"], results)


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # Not sys.exit: the stdin reader is still blocked in a read, and Ray's own threads
    # need not be joined; the cluster ends this job's workers when the driver is gone.
    os._exit(code)
