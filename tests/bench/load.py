#!/usr/bin/env python3
"""Load and soak (docs/BENCHMARKS.md): SUBMITTERS threads each upload JOBS small drives,
alternating between the daemons; POLLERS threads poll the dashboards' /api/jobs the whole
time. Counts every request that failed, then checks that every job ended SUCCEEDED exactly
once (attempts == 1). Prints one JSON line of results.
  load.py --servers H:P,H:P --dashboards H:P,H:P --drive F --trajectory T [--submitters 20]
          [--jobs 3] [--pollers 50]"""
import argparse, hashlib, json, os, sys, threading, time, urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.environ.get("SSCREG_PY_STUBS", os.path.join(HERE, "..", "..", "build", "proto", "python")))
import grpc  # noqa: E402
from sscreg.v1 import registration_pb2 as pb  # noqa: E402
from sscreg.v1 import registration_pb2_grpc as rpc  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--servers", required=True)
ap.add_argument("--dashboards", required=True)
ap.add_argument("--drive", required=True)
ap.add_argument("--trajectory", required=True)
ap.add_argument("--submitters", type=int, default=20)
ap.add_argument("--jobs", type=int, default=3)
ap.add_argument("--pollers", type=int, default=50)
a = ap.parse_args()
servers, dashboards = a.servers.split(","), a.dashboards.split(",")
data = open(a.drive, "rb").read()
traj = open(a.trajectory, "rb").read()
digest = hashlib.sha256(data).hexdigest()
lock = threading.Lock()
stats = {"submits": 0, "submit_failures": [], "polls": 0, "poll_failures": [], "poll_ms": []}
ids = []
done = threading.Event()


def requests_for(name):
    spec = pb.JobSpec(name=name, expected_size=len(data), sha256=digest, trajectory_csv=traj)
    yield pb.SubmitRequest(spec=spec)
    for i in range(0, len(data), 1 << 20):
        yield pb.SubmitRequest(chunk=data[i:i + (1 << 20)])


def submitter(k):
    for n in range(a.jobs):
        server = servers[(k + n) % len(servers)]
        stub = rpc.RegistrationStub(grpc.insecure_channel(server, options=[("grpc.max_receive_message_length", 8 << 20)]))
        try:
            job = stub.Submit(requests_for("load %d.%d" % (k, n)), timeout=120)
            with lock:
                stats["submits"] += 1
                ids.append(job.id)
        except grpc.RpcError as e:
            with lock:
                stats["submit_failures"].append("%s: %s" % (e.code().name, e.details()))


def poller(k):
    url = "http://%s/api/jobs?limit=100" % dashboards[k % len(dashboards)]
    while not done.is_set():
        t0 = time.time()
        try:
            with urllib.request.urlopen(url, timeout=10) as r:
                json.loads(r.read())
            with lock:
                stats["polls"] += 1
                stats["poll_ms"].append(1000 * (time.time() - t0))
        except Exception as e:  # noqa: BLE001 - any failure counts
            with lock:
                stats["poll_failures"].append(str(e))
        time.sleep(0.5)


t_start = time.time()
pollers = [threading.Thread(target=poller, args=(k,), daemon=True) for k in range(a.pollers)]
for p in pollers:
    p.start()
subs = [threading.Thread(target=submitter, args=(k,)) for k in range(a.submitters)]
for s in subs:
    s.start()
for s in subs:
    s.join()
t_uploaded = time.time()
# Every job to its end (any daemon answers for any job).
stub = rpc.RegistrationStub(grpc.insecure_channel(servers[0]))
final = {}
while len(final) < len(ids):
    for i in ids:
        if i in final:
            continue
        j = stub.GetJob(pb.GetJobRequest(id=i), timeout=10)
        if j.state in (pb.JOB_STATE_SUCCEEDED, pb.JOB_STATE_FAILED, pb.JOB_STATE_CANCELLED):
            final[i] = j
    time.sleep(1)
t_end = time.time()
done.set()
for p in pollers:
    p.join()
ms = sorted(stats["poll_ms"])
print(json.dumps({
    "submitters": a.submitters, "jobs_per_submitter": a.jobs, "pollers": a.pollers,
    "jobs_accepted": stats["submits"], "submit_failures": len(stats["submit_failures"]),
    "succeeded": sum(1 for j in final.values() if j.state == pb.JOB_STATE_SUCCEEDED),
    "ran_more_than_once": sum(1 for j in final.values() if j.attempts != 1),
    "polls": stats["polls"], "poll_failures": len(stats["poll_failures"]),
    "poll_p50_ms": round(ms[len(ms) // 2], 1) if ms else None, "poll_p99_ms": round(ms[int(len(ms) * 0.99)], 1) if ms else None,
    "upload_phase_s": round(t_uploaded - t_start, 1), "total_s": round(t_end - t_start, 1),
    "first_failures": (stats["submit_failures"] + stats["poll_failures"])[:3],
}))
