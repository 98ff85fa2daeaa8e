#![cfg(feature = "sumo")]
//! The scale-out test: a real two-node Ray cluster on this machine runs a 200-seed
//! regression through the real `lcsim` binary and real SUMO (`--engine ray`), loses its
//! worker node mid-sweep (raylet SIGKILLed), and still gives, seed by seed, exactly the
//! local engine's results (all but the timing fields) with every seed present once and
//! the same gate; a cancelled sweep's Ray tasks end.
//!
//! Network rule: Ray binds and advertises the machine's interface address even when told
//! 127.0.0.1, so the cluster, lcsim and the driver run in namespaces of their own:
//! `unshare --net` with only `lo` up (all traffic on loopback), `--pid --fork
//! --mount-proc` so that `ray stop --force` sees only this test's Ray and every process
//! left dies with the namespace. Without `unshare` (not root, no user namespaces) the test
//! says so and skips; it never starts Ray on the real interface.

mod common;

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// Seeds of the sweep (at least 200), simulated seconds per run.
const SEEDS: &str = "0..200";
const SEED_COUNT: usize = 200;
const DURATION: &str = "8";
/// The worker nodes' node-manager ports: how the script finds their raylets to kill (the
/// first is lost during the server's sweep, the second during the regression).
const WORKER_NODE_PORT: u16 = 62000;
const SECOND_WORKER_NODE_PORT: u16 = 62001;

/// The cluster's life, run under `unshare`: two nodes of one CPU each (this machine has
/// two cores), the sweep with the worker node's raylet killed once that node has finished
/// a task, then a second sweep cancelled with SIGTERM, then everything stopped. Every
/// outcome goes into files under $DIR for the test to read.
const SCRIPT: &str = r#"
set -u
ip link set lo up || { echo "cannot bring lo up" > "$DIR/fail"; exit 1; }
export RAY_USAGE_STATS_ENABLED=0
RAY="$VENV/bin/ray"
NODE="--node-ip-address 127.0.0.1 --num-cpus 1 --object-store-memory 100000000 --disable-usage-stats"
"$RAY" start --head --port 6379 --include-dashboard=false $NODE --temp-dir "$DIR/ray-head" \
    > "$DIR/head.log" 2>&1 || { echo "ray start --head failed" > "$DIR/fail"; exit 1; }
"$RAY" start --address 127.0.0.1:6379 --node-manager-port $PORT $NODE --temp-dir "$DIR/ray-w2" \
    > "$DIR/w2.log" 2>&1 || { echo "ray start --address failed" > "$DIR/fail"; exit 1; }

# Lose the worker node on port $1 once it has finished a task (in the task log $2) and
# started its next one, so a task is surely lost with it. Task starts name the node by its
# id, the driver's "done" lines by its address: the "end" line of the same task links the
# two. The node is lost as a machine is: its raylet and the worker running its task (with
# that worker's `lcsim batch`) die at once. A raylet killed alone leaves its worker
# running, which may still finish its task and hand the result to the driver directly
# (seen in CI): then nothing was lost and nothing retried.
lose_node() {
    i=0
    while [ $i -lt 1200 ] && ! grep -q "node 127.0.0.1:$1" "$2" 2>/dev/null; do
        sleep 0.1; i=$((i+1))
    done
    TASK=$(grep "node 127.0.0.1:$1" "$2" | head -n 1 | awk '{print $3}')
    ID=$(grep "^end task $TASK node" "$2" | awk '{print $5}')
    i=0
    while [ $i -lt 1200 ] && [ "$(grep -c "^start task .* node $ID" "$2")" -lt 2 ]; do
        sleep 0.05; i=$((i+1))
    done
    WORKER=$(grep "^start task .* node $ID" "$2" | tail -n 1 | awk '{print $7}')
    RAYLET=$(pgrep -f "raylet.*--node_manager_port=$1")
    if [ -n "$RAYLET" ]; then
        BATCH=$(pgrep -P "$WORKER" 2>/dev/null)
        kill -9 $RAYLET $WORKER $BATCH 2>/dev/null
        echo "killed raylet $RAYLET worker $WORKER" >> "$2"
    fi
}

# A usage error on the reachable loopback: nothing listens on port 1.
"$LCSIM" report --seeds 0..2 --duration 1 --engine ray --address 127.0.0.1:1 --out "$DIR/nowhere" \
    > /dev/null 2> "$DIR/nowhere.err"
echo $? > "$DIR/nowhere.code"

# The server's sweeps on the cluster: first a sweep of traffic seeds during which the
# worker node is lost; then the same sweeps as the local server's, then a large one
# cancelled once its first task has started.
LCSIM_RAY_LOG="$DIR/server-tasks.log" "$LCSIM" serve --addr 127.0.0.1:18080 \
    --db "$DIR/ray.sqlite" --ray-address 127.0.0.1:6379 --ray-runs-per-task 4 \
    > "$DIR/serve.out" 2> "$DIR/serve.err" &
SERVER=$!
LCSIM_RAY_LOG="$DIR/server-tasks.log" "$VENV/bin/python" -c "$CLIENT" 127.0.0.1:18080 \
    "$DIR/ray-server.json" cancel > "$DIR/client.log" 2>&1 &
CLIENT_PID=$!
lose_node $PORT "$DIR/server-tasks.log"
wait $CLIENT_PID
echo $? > "$DIR/client.code"
# The cancelled sweep's tasks end on the cluster: no `lcsim batch` is left.
i=0
while [ $i -lt 150 ] && pgrep -f "$LCSIM batch" > /dev/null; do sleep 0.1; i=$((i+1)); done
pgrep -f "$LCSIM batch" > /dev/null && echo yes > "$DIR/server-cancel.batch-after"
kill -TERM $SERVER
wait $SERVER
echo $? > "$DIR/serve.code"

# A new worker node for the rest, as a cluster's autoscaler would bring one.
"$RAY" start --address 127.0.0.1:6379 --node-manager-port $PORT2 $NODE --temp-dir "$DIR/ray-w3" \
    > "$DIR/w3.log" 2>&1 || { echo "ray start --address (second worker) failed" > "$DIR/fail"; exit 1; }

# `lcsim sweep` on the cluster: the first of the server's sweeps from the command line,
# through Ray Client (`ray://`, the head's client server), as is a seed report.
"$LCSIM" report --seeds 0..20 --duration $DURATION --controllers cdt-apf-mpc --engine ray \
    --address ray://127.0.0.1:10001 --workers 1 --runs-per-task 5 --out "$DIR/ray-client" \
    > /dev/null 2> "$DIR/ray-client.err"
echo $? > "$DIR/ray-client.code"
"$LCSIM" sweep "$DIR/cli-sweep.json" --engine ray --address ray://127.0.0.1:10001 --workers 1 \
    --runs-per-task 4 --out "$DIR/cli-ray" > "$DIR/cli-ray.out" 2> "$DIR/cli-ray.err"
echo $? > "$DIR/cli-ray.code"
# Ray Client's own logs, for the assertion's message if a ray:// connection failed.
tail -n 40 "$DIR"/ray-head/session_latest/logs/ray_client_server*.err > "$DIR/ray-client.logs" 2>&1

# The sweep, gated on the local engine's baseline.
LCSIM_RAY_LOG="$DIR/tasks.log" "$LCSIM" regress --seeds $SEEDS --duration $DURATION \
    --controllers cdt-apf-mpc --engine ray --address 127.0.0.1:6379 --workers 1 \
    --runs-per-task 10 --baseline "$DIR/local-baseline.json" --out "$DIR/ray" \
    > "$DIR/ray.out" 2> "$DIR/ray.err" &
SWEEP=$!
lose_node $PORT2 "$DIR/tasks.log"
wait $SWEEP
echo $? > "$DIR/ray.code"

# Cancelling: SIGTERM to lcsim once a task runs; its Ray tasks and their `lcsim batch`
# processes must end.
LCSIM_RAY_LOG="$DIR/cancel.log" "$LCSIM" report --seeds 1000..1100 --duration $DURATION \
    --engine ray --address 127.0.0.1:6379 --workers 1 --out "$DIR/cancel" \
    > /dev/null 2> "$DIR/cancel.err" &
CANCEL=$!
i=0
while [ $i -lt 600 ] && ! grep -q "^start task" "$DIR/cancel.log" 2>/dev/null; do
    sleep 0.1; i=$((i+1))
done
pgrep -f "$LCSIM batch" > /dev/null && echo yes > "$DIR/cancel.batch-before"
kill -TERM $CANCEL
wait $CANCEL
i=0
while [ $i -lt 150 ] && pgrep -f "$LCSIM batch" > /dev/null; do sleep 0.1; i=$((i+1)); done
pgrep -f "$LCSIM batch" > /dev/null && echo yes > "$DIR/cancel.batch-after"

"$RAY" stop --force > "$DIR/stop.log" 2>&1
echo done > "$DIR/finished"
"#;

/// The server's sweeps: SUMO runs of built-in scenarios and traffic seeds under two
/// controllers with their traces, and constant-speed runs with their summaries only.
const SERVER_SWEEPS: &str = r#"[
  {"scenarios": ["paper-medium", "seed:5", "seed:6", "seed:7", "seed:8", "seed:9"],
   "controllers": ["cdt-apf-mpc", "sumo"], "world": "sumo", "duration_s": 8,
   "keep_traces": true},
  {"scenarios": ["paper-medium", "paper-high"], "controllers": ["cdt-apf-mpc", "apf-mpc"],
   "aggressiveness": ["auto", 0.3], "world": "kinematic", "duration_s": 6}
]"#;
/// The server's sweep during which the worker node is lost: traffic seeds the local
/// engine's report has too.
const FAULT_SWEEP_SEEDS: u64 = 60;
/// The sweep that is cancelled on the cluster.
const CANCELLED_SWEEP: &str = r#"{"scenarios": ["seed:3000", "seed:3001", "seed:3002",
  "seed:3003", "seed:3004", "seed:3005", "seed:3006", "seed:3007", "seed:3008", "seed:3009",
  "seed:3010", "seed:3011", "seed:3012", "seed:3013", "seed:3014", "seed:3015"],
  "world": "sumo", "duration_s": 20}"#;

/// The API client of the server tests (Python's standard library, so it can run inside
/// the namespace): `CLIENT ADDR OUT MODE`. Runs `$SWEEPS` to the end and writes every
/// run's row, trace and FCD export to OUT; with MODE `cancel` it then posts
/// `$CANCELLED_SWEEP`, deletes it once `$LCSIM_RAY_LOG` shows its first task started (or,
/// without a log, at once) and records what became of its runs.
const CLIENT: &str = r#"
import json, os, sys, time, urllib.error, urllib.request
base, out, mode = "http://" + sys.argv[1] + "/api", sys.argv[2], sys.argv[3]

def call(method, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, method=method,
                                 headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")

for _ in range(600):
    try:
        call("GET", "/health")
        break
    except OSError:
        time.sleep(0.1)

def finish(sweep_id, limit):
    t0 = time.time()
    while time.time() - t0 < limit:
        code, view = call("GET", "/sweeps/" + sweep_id)
        if view["finished"] == view["total"]:
            return view
        time.sleep(0.3)
    sys.exit("sweep " + sweep_id + " did not finish")

result = {"sweeps": [], "runs": []}
if os.environ.get("FAULT_SWEEP"):
    code, accepted = call("POST", "/sweeps", json.loads(os.environ["FAULT_SWEEP"]))
    assert code == 202, (code, accepted)
    result["fault"] = finish(accepted["id"], 900)
for sweep in json.loads(os.environ["SWEEPS"]):
    code, accepted = call("POST", "/sweeps", sweep)
    assert code == 202, (code, accepted)
    result["sweeps"].append(finish(accepted["id"], 900)["counts"])
    for run_id in accepted["runs"]:
        _, run = call("GET", "/runs/" + run_id)
        trace = call("GET", "/runs/" + run_id + "/trace")
        fcd_req = urllib.request.Request(base + "/runs/" + run_id + "/fcd")
        try:
            with urllib.request.urlopen(fcd_req, timeout=120) as r:
                fcd = r.read().decode()
        except urllib.error.HTTPError as e:
            fcd = e.code
        result["runs"].append({"run": run, "trace": trace, "fcd": fcd})

if mode == "cancel":
    log = os.environ.get("LCSIM_RAY_LOG")
    def starts():
        return open(log).read().count("start task") if log and os.path.exists(log) else 0
    before = starts()
    code, accepted = call("POST", "/sweeps", json.loads(os.environ["CANCELLED_SWEEP"]))
    assert code == 202, (code, accepted)
    t0 = time.time()
    while log and starts() == before and time.time() - t0 < 120:
        time.sleep(0.05)
    result["cancel"] = call("DELETE", "/sweeps/" + accepted["id"])
    result["cancelled"] = finish(accepted["id"], 120)["counts"]
    result["again"] = call("DELETE", "/sweeps/" + accepted["id"])
    result["missing"] = call("DELETE", "/sweeps/s0000000000000000")[0]

json.dump(result, open(out, "w"))
"#;

/// A run as two servers may differ on it only by identity and timing: its row without
/// ids and times, its summary without compute times, its trace without each step's.
fn comparable(entry: &Value) -> Value {
    let mut entry = entry.clone();
    let run = entry["run"].as_object_mut().unwrap();
    for key in [
        "id",
        "sweep_id",
        "created_at_ms",
        "started_at_ms",
        "finished_at_ms",
    ] {
        run.remove(key);
    }
    if let Some(summary) = run.get_mut("summary").and_then(Value::as_object_mut) {
        summary.remove("step_time_us");
    }
    if let Some(steps) = entry["trace"][1].as_array_mut() {
        for step in steps {
            step.as_object_mut().unwrap().remove("step_time_us");
        }
    }
    // SUMO's FCD export without its header comment (when and where SUMO wrote it).
    if let Some(fcd) = entry["fcd"].as_str() {
        let body = fcd
            .find("<fcd-export")
            .map_or(fcd, |i| &fcd[i..])
            .to_owned();
        entry["fcd"] = Value::String(body);
    }
    // A trace that is not kept: its error's code (the message names the run's id).
    if let Some(code) = entry["trace"][1]["error"]["code"]
        .as_str()
        .map(str::to_owned)
    {
        entry["trace"][1] = Value::String(code);
    }
    entry
}

/// The server's runs, keyed by their request (each request once in these sweeps).
fn server_runs(path: &Path) -> (Value, BTreeMap<String, Value>) {
    let result: Value = serde_json::from_slice(&std::fs::read(path).unwrap_or_default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut runs = BTreeMap::new();
    for entry in result["runs"].as_array().unwrap() {
        let key = entry["run"]["request"].to_string();
        assert!(
            runs.insert(key.clone(), comparable(entry)).is_none(),
            "{key} twice"
        );
    }
    (result, runs)
}

/// `lcsim sweep`'s rows (OUT/sweep.json, in the sweep's order) with what identifies a
/// request and its outcome, without compute times; each run's request and parameters
/// from its runs/ result.json.
fn cli_rows(out: &Path) -> Vec<Value> {
    let view: Value = serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", out.display()));
    view["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| {
            let mut summary = row["summary"].clone();
            summary.as_object_mut().unwrap().remove("step_time_us");
            let id = row["id"].as_str().unwrap();
            let result: Value = serde_json::from_slice(
                &std::fs::read(out.join("runs").join(format!("{id}.json"))).unwrap(),
            )
            .unwrap();
            let first = &result["trace"][0];
            serde_json::json!({
                "status": row["status"],
                "summary": summary,
                "scenario": row["scenario"],
                "controller": row["controller"],
                "params": result["params"],
                "first_step_ego": first["ego"],
                "steps": result["trace"].as_array().unwrap().len(),
            })
        })
        .collect()
}

/// Whether this process may make namespaces: `unshare` exists and works here.
fn unshare_works() -> bool {
    Command::new("unshare")
        .args(["--net", "--pid", "--fork", "--mount-proc", "true"])
        .status()
        .is_ok_and(|s| s.success())
}

/// A SeedRun without its timing: `wall_s`, and the summary's per-step compute times (the
/// machine's, not the seed's).
fn without_timing(run: &Value) -> Value {
    let mut run = run.clone();
    let obj = run.as_object_mut().unwrap();
    obj.remove("wall_s");
    if let Some(summary) = obj.get_mut("summary").and_then(Value::as_object_mut) {
        summary.remove("step_time_us");
    }
    run
}

/// report.json's runs by seed (each seed once: a second copy fails the test).
fn runs_by_seed(out: &Path) -> BTreeMap<u64, Value> {
    let report: Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let mut runs = BTreeMap::new();
    for run in report["runs"].as_array().unwrap() {
        let seed = run["seed"].as_u64().unwrap();
        assert!(
            runs.insert(seed, without_timing(run)).is_none(),
            "{}: seed {seed} counted twice",
            out.display()
        );
    }
    runs
}

/// report.json's per-controller figures without the compute-time ones.
fn controller_figures(out: &Path) -> Value {
    let mut report: Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let mut controllers = report["controllers"].take();
    for c in controllers.as_array_mut().unwrap() {
        let c = c.as_object_mut().unwrap();
        c.remove("step_time_p50_us");
        c.remove("step_time_p99_us");
    }
    controllers
}

/// A child process killed when the test is done with it (or fails).
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn a_sweep_on_two_ray_nodes_matches_the_local_engine_and_survives_a_lost_node() {
    let venv = common::venv_python()
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    if !venv.join("bin/ray").exists() {
        panic!(
            "Ray is not installed in {}: run `make setup`",
            venv.display()
        );
    }
    if !unshare_works() {
        eprintln!(
            "SKIPPED: `unshare --net --pid` is not available here (needs root or user \
             namespaces); the Ray cluster test never binds the real interface"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let lcsim = env!("CARGO_BIN_EXE_lcsim");

    // The local engine's results and its baseline (outside the namespace: no network).
    let status = Command::new(lcsim)
        .args([
            "regress",
            "--update",
            "--seeds",
            SEEDS,
            "--duration",
            DURATION,
        ])
        .args([
            "--controllers",
            "cdt-apf-mpc",
            "--workers",
            "2",
            "--baseline",
        ])
        .arg(dir.join("local-baseline.json"))
        .arg("--out")
        .arg(dir.join("local"))
        .status()
        .unwrap();
    assert!(status.success(), "the local engine's sweep failed");

    // The local server's sweeps (loopback, no namespace needed: nothing binds beyond it).
    let local_server = Command::new(lcsim)
        .args(["serve", "--addr", "127.0.0.1:0", "--workers", "2", "--db"])
        .arg(dir.join("local.sqlite"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut local_server = KillOnDrop(local_server);
    let addr = {
        use std::io::BufRead;
        let stdout = local_server.0.stdout.take().unwrap();
        let mut line = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .unwrap();
        line.trim()
            .strip_prefix("lcsim serving on http://")
            .and_then(|l| l.strip_suffix("/api"))
            .unwrap_or_else(|| panic!("no address in `{line}`"))
            .to_string()
    };
    let client = Command::new(common::venv_python())
        .args(["-c", CLIENT, &addr])
        .arg(dir.join("local-server.json"))
        .arg("sweep")
        .env("SWEEPS", SERVER_SWEEPS)
        .status()
        .unwrap();
    assert!(client.success(), "the local server's sweeps");
    drop(local_server);

    let fault_sweep = serde_json::json!({
        "scenarios": (0..FAULT_SWEEP_SEEDS).map(|s| format!("seed:{s}")).collect::<Vec<_>>(),
        "controllers": ["cdt-apf-mpc"],
        "world": "sumo",
        "duration_s": DURATION.parse::<f64>().unwrap(),
    });

    // `lcsim sweep` here, of the server's first sweep.
    let first_sweep = serde_json::from_str::<Value>(SERVER_SWEEPS).unwrap()[0].clone();
    std::fs::write(dir.join("cli-sweep.json"), first_sweep.to_string()).unwrap();
    let status = Command::new(lcsim)
        .arg("sweep")
        .arg(dir.join("cli-sweep.json"))
        .arg("--out")
        .arg(dir.join("cli-local"))
        .status()
        .unwrap();
    assert!(status.success(), "lcsim sweep on the local engine");

    let status = Command::new("unshare")
        .args([
            "--net",
            "--pid",
            "--fork",
            "--mount-proc",
            "sh",
            "-c",
            SCRIPT,
        ])
        .env("DIR", dir)
        .env("VENV", &venv)
        .env("LCSIM", lcsim)
        .env("LCSIM_PYTHON", common::venv_python())
        .env("PORT", WORKER_NODE_PORT.to_string())
        .env("PORT2", SECOND_WORKER_NODE_PORT.to_string())
        .env("FAULT_SWEEP", fault_sweep.to_string())
        .env("SEEDS", SEEDS)
        .env("DURATION", DURATION)
        .env("CLIENT", CLIENT)
        .env("SWEEPS", SERVER_SWEEPS)
        .env("CANCELLED_SWEEP", CANCELLED_SWEEP)
        .status()
        .unwrap();
    let tasks_log = read(&dir.join("tasks.log"));
    let context = format!(
        "fail: {}\nsweep stderr:\n{}\ntasks:\n{tasks_log}",
        read(&dir.join("fail")),
        read(&dir.join("ray.err"))
    );
    assert!(status.success(), "{context}");
    assert_eq!(read(&dir.join("finished")).trim(), "done", "{context}");

    // A cluster nobody listens at: a usage error naming the address.
    assert_eq!(read(&dir.join("nowhere.code")).trim(), "2");
    assert!(
        read(&dir.join("nowhere.err")).contains("127.0.0.1:1"),
        "{}",
        read(&dir.join("nowhere.err"))
    );

    // The gate passed on the Ray engine's results (exit 0: nothing regressed against the
    // local engine's baseline).
    assert_eq!(read(&dir.join("ray.code")).trim(), "0", "{context}");

    // The server's sweeps on Ray: the same store rows, traces and FCD exports as the local
    // server's, run by run.
    let server_context = format!(
        "client:\n{}\nserver:\n{}\ntasks:\n{}",
        read(&dir.join("client.log")),
        read(&dir.join("serve.err"))
            .lines()
            .filter(|l| !l.contains("[state-dump]"))
            .collect::<Vec<_>>()
            .join("\n"),
        read(&dir.join("server-tasks.log"))
    );
    assert_eq!(
        read(&dir.join("client.code")).trim(),
        "0",
        "{server_context}"
    );
    assert_eq!(
        read(&dir.join("serve.code")).trim(),
        "0",
        "{server_context}"
    );
    let (local_result, local_runs) = server_runs(&dir.join("local-server.json"));
    let (ray_result, ray_runs) = server_runs(&dir.join("ray-server.json"));
    assert_eq!(local_runs.len(), 20);
    assert_eq!(ray_result["sweeps"], local_result["sweeps"]);
    assert_eq!(
        ray_runs.keys().collect::<Vec<_>>(),
        local_runs.keys().collect::<Vec<_>>()
    );
    for (request, local) in &local_runs {
        assert_eq!(local["run"]["status"], "succeeded", "{request}: {local}");
        let kept = local["run"]["keep_trace"] == true;
        // Kept traces came back whole; the others answer 404 on both servers.
        assert_eq!(local["trace"][0], if kept { 200 } else { 404 }, "{request}");
        assert_eq!(&ray_runs[request], local, "{request}: Ray vs local server");
    }
    // The sweep that lost the worker node: every run succeeded once, and each is the
    // local engine's run of that seed; the lost task ran again.
    let fault = &ray_result["fault"];
    assert_eq!(
        fault["counts"]["succeeded"], FAULT_SWEEP_SEEDS,
        "{server_context}"
    );
    let local_seeds = runs_by_seed(&dir.join("local"));
    for row in fault["runs"].as_array().unwrap() {
        let seed: u64 = row["scenario"].as_str().unwrap()[5..].parse().unwrap();
        let mut summary = row["summary"].clone();
        summary.as_object_mut().unwrap().remove("step_time_us");
        assert_eq!(
            summary, local_seeds[&seed]["summary"],
            "seed {seed}: server on Ray vs local"
        );
    }
    let server_tasks = read(&dir.join("server-tasks.log"));
    let (before, after) = server_tasks
        .split_once("killed raylet")
        .unwrap_or_else(|| panic!("the server's worker node was never lost:\n{server_context}"));
    let lost_node = format!("node 127.0.0.1:{WORKER_NODE_PORT}");
    assert!(before.contains(&lost_node), "{server_context}");
    assert!(
        !after.lines().any(|l| l.contains(&lost_node)),
        "{server_context}"
    );
    let fault_tasks = (FAULT_SWEEP_SEEDS as usize).div_ceil(4);
    // The fault sweep's tasks are the server's first (ids 0..fault_tasks): more starts
    // than tasks, since the lost one ran again.
    let fault_starts = server_tasks
        .lines()
        .filter_map(|l| {
            l.strip_prefix("start task ")?
                .split(' ')
                .next()?
                .parse::<usize>()
                .ok()
        })
        .filter(|&task| task < fault_tasks)
        .count();
    assert!(
        fault_starts > fault_tasks,
        "the lost task ran again:\n{server_context}"
    );

    // Ray ran the sweeps' runs (none fell back to this machine's pool): 12 + 8 runs in
    // tasks of 4.
    let done_runs: usize = server_tasks
        .lines()
        .filter(|l| l.starts_with("done task"))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<usize>().ok())
        .sum();
    assert!(
        done_runs >= FAULT_SWEEP_SEEDS as usize + 20,
        "{server_context}"
    );
    // Through Ray Client (`ray://`): the local engine's first 20 seeds.
    assert_eq!(
        read(&dir.join("ray-client.code")).trim(),
        "0",
        "{}\nRay Client's logs:\n{}",
        read(&dir.join("ray-client.err")),
        read(&dir.join("ray-client.logs"))
    );
    let client_seeds = runs_by_seed(&dir.join("ray-client"));
    assert_eq!(client_seeds.len(), 20);
    for (seed, run) in &client_seeds {
        assert_eq!(run, &local_seeds[seed], "seed {seed}: ray:// vs local");
    }

    // `lcsim sweep` on Ray and here: the same rows, which are the server's.
    assert_eq!(
        read(&dir.join("cli-ray.code")).trim(),
        "0",
        "{}\nRay Client's logs:\n{}",
        read(&dir.join("cli-ray.err")),
        read(&dir.join("ray-client.logs"))
    );
    let cli_local = cli_rows(&dir.join("cli-local"));
    assert_eq!(cli_local.len(), 12);
    assert_eq!(cli_rows(&dir.join("cli-ray")), cli_local);
    for row in &cli_local {
        let server = local_runs
            .values()
            .map(|entry| &entry["run"])
            .find(|run| {
                run["request"]["scenario"] == row["scenario"]
                    && run["request"]["controller"] == row["controller"]
                    && run["request"]["world"] == "sumo"
            })
            .unwrap_or_else(|| panic!("no server run like {row}"));
        assert_eq!(
            row["summary"], server["summary"],
            "lcsim sweep vs server: {row}"
        );
        assert_eq!(row["params"], server["params"], "{row}");
    }

    // The cancelled sweep: some runs were stopped, none was left running, its tasks
    // ended on the cluster, and cancelling again or a sweep that does not exist is clean.
    let cancel = &ray_result["cancel"];
    assert_eq!(cancel[0], 200, "{cancel}");
    let stopped =
        cancel[1]["cancelled"].as_u64().unwrap() + cancel[1]["cancelling"].as_u64().unwrap();
    assert!(stopped > 0, "{cancel}");
    let counts = &ray_result["cancelled"];
    assert_eq!(counts["running"], 0, "{counts}");
    assert_eq!(counts["queued"], 0, "{counts}");
    assert!(counts["cancelled"].as_u64().unwrap() > 0, "{counts}");
    assert_eq!(ray_result["again"][1]["cancelled"], 0);
    assert_eq!(ray_result["again"][1]["cancelling"], 0);
    assert_eq!(ray_result["missing"], 404);
    assert!(server_tasks.contains("cancel task"), "{server_context}");
    assert_eq!(
        read(&dir.join("server-cancel.batch-after")).trim(),
        "",
        "`lcsim batch` outlived the server's cancelled sweep:\n{server_context}"
    );

    // Both nodes worked; the worker node was killed mid-sweep and did nothing after;
    // its unfinished task ran again (more starts than tasks).
    let (before, after) = tasks_log
        .split_once("killed raylet")
        .unwrap_or_else(|| panic!("the worker node's raylet was never killed:\n{context}"));
    let worker_node = format!("node 127.0.0.1:{SECOND_WORKER_NODE_PORT}");
    assert!(before.contains(&worker_node), "{context}");
    assert!(
        !after.lines().any(|l| l.contains(&worker_node)),
        "{context}"
    );
    let tasks = SEED_COUNT.div_ceil(10);
    let starts = tasks_log
        .lines()
        .filter(|l| l.starts_with("start task"))
        .count();
    let done = tasks_log
        .lines()
        .filter(|l| l.starts_with("done task"))
        .count();
    assert_eq!(done, tasks, "every task's results taken once:\n{context}");
    assert!(starts > tasks, "the lost task ran again:\n{context}");

    // Seed by seed, the same results as the local engine; each seed exactly once.
    let local = runs_by_seed(&dir.join("local"));
    let ray = runs_by_seed(&dir.join("ray"));
    assert_eq!(local.len(), SEED_COUNT);
    assert_eq!(
        ray.keys().collect::<Vec<_>>(),
        local.keys().collect::<Vec<_>>()
    );
    for (seed, run) in &local {
        assert!(run["summary"].is_object(), "seed {seed} failed: {run}");
        assert_eq!(&ray[seed], run, "seed {seed}: Ray vs local");
    }
    assert_eq!(
        controller_figures(&dir.join("ray")),
        controller_figures(&dir.join("local"))
    );

    // The cancelled sweep had `lcsim batch` running, and none was left after SIGTERM.
    assert_eq!(
        read(&dir.join("cancel.batch-before")).trim(),
        "yes",
        "{}",
        read(&dir.join("cancel.err"))
    );
    assert_eq!(
        read(&dir.join("cancel.batch-after")).trim(),
        "",
        "`lcsim batch` outlived its cancelled sweep: {}",
        read(&dir.join("cancel.err"))
    );
}

#[test]
fn the_ray_engine_refuses_missing_flags_and_a_python_without_ray() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str], python: &Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args(["report", "--seeds", "0..2", "--duration", "1", "--out"])
            .arg(dir.path().join("out"))
            .args(args)
            .env("LCSIM_PYTHON", python)
            .output()
            .unwrap();
        (
            out.status.code().unwrap(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let venv = common::venv_python();
    let (code, err) = run(&["--engine", "ray"], &venv);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--address"), "{err}");
    let (code, err) = run(&["--address", "127.0.0.1:6379"], &venv);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--engine ray"), "{err}");
    let (code, err) = run(
        &[
            "--engine",
            "ray",
            "--address",
            "x:1",
            "--runs-per-task",
            "0",
        ],
        &venv,
    );
    assert_eq!(code, 2, "{err}");
    // A Python without Ray (a plain venv of our own): exit 2, naming `make setup`.
    let bare = dir.path().join("bare");
    let made = Command::new("python3")
        .args(["-m", "venv", "--without-pip"])
        .arg(&bare)
        .status()
        .unwrap();
    assert!(made.success());
    let (code, err) = run(
        &["--engine", "ray", "--address", "127.0.0.1:1"],
        &bare.join("bin/python"),
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("make setup"), "{err}");

    // A server whose sweeps are to run on a cluster that is not there does not start:
    // exit 2 naming the address; and its task size is checked first.
    let serve = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args(["serve", "--addr", "127.0.0.1:0", "--db"])
            .arg(dir.path().join("serve.sqlite"))
            .args(extra)
            .env("LCSIM_PYTHON", &venv)
            .output()
            .unwrap();
        (
            out.status.code().unwrap(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = serve(&["--ray-address", "127.0.0.1:1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("127.0.0.1:1"), "{err}");
    let (code, err) = serve(&["--ray-address", "127.0.0.1:1", "--ray-runs-per-task", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--ray-runs-per-task"), "{err}");

    // `lcsim batch` refuses a bad job list with a usage error, not a panic.
    let mut batch = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .arg("batch")
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    batch
        .stdin
        .take()
        .unwrap()
        .write_all(br#"[{"request": {"scenario": "seed:1", "world": "sumo", "controller": "nobody"}, "keep_trace": false}]"#)
        .unwrap();
    let out = batch.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
