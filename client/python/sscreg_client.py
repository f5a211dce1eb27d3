#!/usr/bin/python3
"""A second, independent client of sscregd in Python (Debian's python3-grpcio).

Stubs are generated from proto/sscreg/v1/registration.proto at build time into
build/proto/python (never committed); point SSCREG_PY_STUBS elsewhere if needed.

  sscreg_client.py --server 127.0.0.1:50051 submit DRIVE.las [MORE.las ...] [--trajectory T.csv] [--wait]
  sscreg_client.py watch JOB_ID
  sscreg_client.py fetch JOB_ID --out DIR
  sscreg_client.py health

The token comes from --token or $SSCREG_TOKEN. Exit codes: 0 ok, 1 the job or call failed,
2 usage, 3 the server refused the input (INVALID_ARGUMENT / NOT_FOUND), 4 the job succeeded
but registered no fragment (its cloud is the drive as delivered). A succeeded job's warnings
go to stderr.
"""
import argparse
import hashlib
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.environ.get("SSCREG_PY_STUBS", os.path.join(HERE, "..", "..", "build", "proto", "python")))

import grpc  # noqa: E402
from sscreg.v1 import registration_pb2 as pb  # noqa: E402
from sscreg.v1 import registration_pb2_grpc as rpc  # noqa: E402

CHUNK = 1 << 20


def metadata(args):
    token = args.token or os.environ.get("SSCREG_TOKEN", "")
    return (("authorization", "Bearer " + token),) if token else ()


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def requests(args):
    # One file: its size and checksum in the spec. Several (one drive): JobSpec.files, and
    # their bytes one after another.
    spec = pb.JobSpec(name=args.name or os.path.basename(args.files[0]))
    if len(args.files) == 1:
        spec.expected_size = os.path.getsize(args.files[0])
        spec.sha256 = sha256_of(args.files[0])
    else:
        for path in args.files:
            spec.files.add(name=os.path.basename(path), size=os.path.getsize(path), sha256=sha256_of(path))
    spec.options.fragmentation = args.fragmentation
    spec.options.coarse = args.coarse
    spec.options.motion = args.motion
    spec.options.stops = args.stops
    if args.config:
        with open(args.config, encoding="utf-8") as c:
            spec.options.settings = c.read()
    if args.trajectory:
        with open(args.trajectory, "rb") as t:
            spec.trajectory_csv = t.read()
    yield pb.SubmitRequest(spec=spec)
    for path in args.files:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(CHUNK), b""):
                yield pb.SubmitRequest(chunk=block)


STATES = {v: k[len("JOB_STATE_"):].lower() for k, v in pb.JobState.items()}


def watch(stub, args, job_id):
    last = None
    for event in stub.WatchJob(pb.WatchJobRequest(id=job_id), metadata=metadata(args)):
        last = event.job
        print("%-10s %-10s %5.1f%%" % (STATES[last.state], last.stage, last.percent), file=sys.stderr)
    return last


def end_code(job):
    """0 succeeded, 4 succeeded without registering a fragment, 1 otherwise; caveats on stderr."""
    if job.state != pb.JOB_STATE_SUCCEEDED:
        if job.error:
            print("sscreg_client: job %s %s: %s" % (job.id, STATES[job.state], job.error), file=sys.stderr)
        return 1
    for line in filter(None, job.warning.split("\n")):
        print("sscreg_client: job %s: %s" % (job.id, line), file=sys.stderr)
    return 4 if job.fragments_total > 0 and job.fragments_failed == job.fragments_total else 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--server", default=os.environ.get("SSCREG_SERVER", "127.0.0.1:50051"))
    p.add_argument("--token", default="")
    sub = p.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("submit")
    s.add_argument("files", nargs="+", help="the drive; several files are registered as one drive")
    s.add_argument("--trajectory")
    s.add_argument("--name")
    # Not given: sent empty, the daemon's registration settings decide.
    s.add_argument("--fragmentation", default="")
    s.add_argument("--coarse", default="")
    s.add_argument("--motion", default="", choices=["", "linear", "rigid"])
    s.add_argument("--stops", default="", choices=["", "join", "off"])
    s.add_argument("--config", help="registration settings for this job (YAML or JSON, docs/CONFIG.md)")
    s.add_argument("--wait", action="store_true")
    w = sub.add_parser("watch")
    w.add_argument("id")
    f = sub.add_parser("fetch")
    f.add_argument("id")
    f.add_argument("--out", required=True)
    sub.add_parser("health")
    args = p.parse_args()

    channel = grpc.insecure_channel(args.server)
    stub = rpc.RegistrationStub(channel)
    try:
        if args.verb == "health":
            # grpc.health.v1.Health/Check without stubs: an empty request; the reply's field 1
            # is the status enum (1 SERVING, 2 NOT_SERVING).
            check = channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=lambda b: b,
                                        response_deserializer=lambda b: b)
            reply = check(b"", timeout=10)
            status = {b"\x08\x01": "SERVING", b"\x08\x02": "NOT_SERVING"}.get(reply, "UNKNOWN")
            print(status)
            return 0 if status == "SERVING" else 1
        if args.verb == "submit":
            job = stub.Submit(requests(args), metadata=metadata(args))
            if args.wait:
                job = watch(stub, args, job.id)
            print(job.id)
            return end_code(job) if args.wait else 0
        if args.verb == "watch":
            job = watch(stub, args, args.id)
            print(STATES[job.state])
            return end_code(job)
        if args.verb == "fetch":
            os.makedirs(args.out, exist_ok=True)
            artifacts = ["report.json", "report.html"]
            for artifact in artifacts:
                path = os.path.join(args.out, artifact)
                total, got = None, 0
                with open(path + ".part", "wb") as out:
                    for chunk in stub.Download(pb.DownloadRequest(id=args.id, artifact=artifact), metadata=metadata(args)):
                        if total is None:
                            total = chunk.total_size
                        out.write(chunk.data)
                        got += len(chunk.data)
                if got != total:
                    print("sscreg_client: %s: received %d of %d bytes" % (artifact, got, total), file=sys.stderr)
                    return 1
                os.replace(path + ".part", path)
                if artifact == "report.html":  # the report names the corrected clouds
                    with open(os.path.join(args.out, "report.json")) as f:
                        outputs = json.load(f).get("outputs") or {}
                    clouds = outputs.get("clouds") or [outputs.get("cloud") or "registered.las"]
                    artifacts += [c for c in clouds if os.path.basename(c) == c]
            print(args.out)
            return 0
    except grpc.RpcError as e:
        print("sscreg_client: %s: %s" % (e.code().name.lower(), e.details()), file=sys.stderr)
        return 3 if e.code() in (grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.NOT_FOUND) else 1
    return 2


if __name__ == "__main__":
    sys.exit(main())
