#!/usr/bin/python3
"""A second, independent client of sscregd in Python (Debian's python3-grpcio).

Stubs are generated from proto/sscreg/v1/registration.proto at build time into
build/proto/python (never committed); point SSCREG_PY_STUBS elsewhere if needed.

  sscreg_client.py --server 127.0.0.1:50051 submit DRIVE.las [MORE.las ...] [--trajectory T.csv] [--wait]
  scanner_feed | sscreg_client.py stream - --name live-1 [--trajectory T.csv] [--wait]
  sscreg_client.py watch JOB_ID
  sscreg_client.py fetch JOB_ID --out DIR
  sscreg_client.py health

`stream` sends points as they come (a scanner's live feed): text lines "x y z gps_time"
(absolute metres and GPS seconds, separated by spaces, tabs or commas; '#' lines skipped) from a
file or '-' for stdin, in batches of --batch points, each relative to its first point's whole
kilometre, and the batches' checksum after the last one.

The token comes from --token or $SSCREG_TOKEN. Exit codes: 0 ok, 1 the job or call failed,
2 usage, 3 the server refused the input (INVALID_ARGUMENT / NOT_FOUND), 4 the job succeeded
but registered no fragment (its cloud is the drive as delivered). A succeeded job's warnings
go to stderr.
"""
import argparse
import array
import hashlib
import json
import math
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
    job_options(spec, args)
    yield pb.SubmitRequest(spec=spec)
    for path in args.files:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(CHUNK), b""):
                yield pb.SubmitRequest(chunk=block)


def job_options(spec, args):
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


class FeedError(Exception):
    pass


def batch_message(xyz, times, origin):
    b = pb.PointBatch(origin_x=origin[0], origin_y=origin[1], origin_z=origin[2])
    a, t = array.array("f", xyz), array.array("d", times)
    if sys.byteorder == "big":  # the daemon reads little-endian float32 and float64
        a.byteswap()
        t.byteswap()
    b.xyz, b.gps_time = a.tobytes(), t.tobytes()
    return b


def sealed(xyz, times, origin, digest):
    """The batch's message, its payload added to the stream's checksum."""
    b = batch_message(xyz, times, origin)
    digest.update(b.xyz)
    digest.update(b.gps_time)
    return pb.SubmitRequest(points=b)


def stream_requests(args, source, digest):
    """JobSpec, then the feed's lines as point batches, then their checksum (points_sha256)."""
    spec = pb.JobSpec(name=args.name or ("stdin" if args.input == "-" else os.path.basename(args.input)))
    job_options(spec, args)
    yield pb.SubmitRequest(spec=spec)
    xyz, times, origin, sent = [], [], None, 0
    for number, line in enumerate(source, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        try:
            if len(fields) < 4:
                raise ValueError("%d fields" % len(fields))
            x, y, z, t = (float(v) for v in fields[:4])
        except ValueError as e:
            raise FeedError("%s: line %d: expected x y z gps_time (numbers), got '%s' (%s)" % (args.input, number, line[:80], e))
        if not all(math.isfinite(v) for v in (x, y, z, t)):
            raise FeedError("%s: line %d: expected finite x y z gps_time, got '%s'" % (args.input, number, line[:80]))
        if origin is None:
            origin = (round(x / 1000.0) * 1000.0, round(y / 1000.0) * 1000.0, round(z / 1000.0) * 1000.0)
        xyz += (x - origin[0], y - origin[1], z - origin[2])
        times.append(t)
        if len(times) == args.batch:
            yield sealed(xyz, times, origin, digest)
            sent += len(times)
            print("sscreg_client: sent %d points" % sent, file=sys.stderr)
            xyz, times, origin = [], [], None
    if times:
        yield sealed(xyz, times, origin, digest)
        sent += len(times)
    print("sscreg_client: sent %d points in all" % sent, file=sys.stderr)
    yield pb.SubmitRequest(points_sha256=digest.hexdigest())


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
    st = sub.add_parser("stream")
    st.add_argument("input", help="text lines 'x y z gps_time', or - for stdin")
    st.add_argument("--batch", type=int, default=50000, help="points per batch (default 50000)")
    for q in (s, st):
        q.add_argument("--trajectory")
        q.add_argument("--name")
        # Not given: sent empty, the daemon's registration settings decide.
        q.add_argument("--fragmentation", default="")
        q.add_argument("--coarse", default="")
        q.add_argument("--motion", default="", choices=["", "linear", "rigid"])
        q.add_argument("--stops", default="", choices=["", "join", "off"])
        q.add_argument("--config", help="registration settings for this job (YAML or JSON, docs/CONFIG.md)")
        q.add_argument("--wait", action="store_true")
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
        if args.verb == "stream":
            if args.batch < 1:
                print("sscreg_client: --batch: expected at least 1 point, got %d" % args.batch, file=sys.stderr)
                return 2
            source = sys.stdin if args.input == "-" else open(args.input, encoding="utf-8", errors="replace")
            feed_errors = []

            def guarded():  # gRPC swallows a request iterator's exception: keep it, end the stream unchecked
                try:
                    yield from stream_requests(args, source, hashlib.sha256())
                except FeedError as e:
                    feed_errors.append(e)

            with source:
                try:
                    job = stub.Submit(guarded(), metadata=metadata(args))
                except grpc.RpcError:
                    if feed_errors:
                        raise feed_errors[0]
                    raise
                if feed_errors:  # (the daemon refuses a stream without its checksum; should it not)
                    raise feed_errors[0]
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
    except FeedError as e:
        print("sscreg_client: %s" % e, file=sys.stderr)
        return 3
    except OSError as e:
        print("sscreg_client: %s" % e, file=sys.stderr)
        return 3
    except grpc.RpcError as e:
        print("sscreg_client: %s: %s" % (e.code().name.lower(), e.details()), file=sys.stderr)
        return 3 if e.code() in (grpc.StatusCode.INVALID_ARGUMENT, grpc.StatusCode.NOT_FOUND) else 1
    return 2


if __name__ == "__main__":
    sys.exit(main())
