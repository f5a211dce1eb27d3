#!/usr/bin/env bash
# Load and soak on loopback (docs/BENCHMARKS.md): a private PostgreSQL, two sscregd on its
# queue sharing one data directory (dashboards on), then tests/bench/load.py: 20 submitters x
# 3 tiny drives and 50 dashboard pollers until every job ended. Prints the load figures and
# each daemon's RSS after the reference, after the first round of jobs and at the end.
# Several rounds: memory is flat if the later ones end where the earlier did.
#   tests/bench/load.sh [SUBMITTERS] [JOBS] [POLLERS] [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/../.."
SUB=${1:-20}; JOBS=${2:-3}; POLL=${3:-50}; ROUNDS=${4:-2}
./scripts/setup.sh
B=build
W=$(mktemp -d); chmod 755 "$W"
PG=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
AS=""; [ "$(id -u)" -eq 0 ] && { chown postgres "$W"; AS="runuser -u postgres --"; }
PGPORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
$AS "$PG/initdb" -D "$W/pg" -A trust -U postgres --no-sync > /dev/null
$AS "$PG/pg_ctl" -D "$W/pg" -l "$W/pg.log" -w -o "-p $PGPORT -k $W -c listen_addresses=127.0.0.1" start > /dev/null
URL="postgresql://postgres@127.0.0.1:$PGPORT/postgres"
cleanup() { kill -TERM ${P1:-} ${P2:-} 2>/dev/null || true; wait 2>/dev/null || true; $AS "$PG/pg_ctl" -D "$W/pg" -m fast stop > /dev/null || true; rm -rf "$W"; }
trap cleanup EXIT
[ -f /tmp/sscreg-bench-load/sim/source.las ] || "$B/client/sscreg" simulate --preset tiny --seed 1 --out /tmp/sscreg-bench-load/sim > /dev/null
S=/tmp/sscreg-bench-load/sim
mkdir -p "$W/data"; [ "$(id -u)" -eq 0 ] && chown -R root "$W/data"
# One tenant submits everything: its limits are raised so that no request is refused by design.
printf 'limits:\n  max_concurrent_uploads: 64\n  max_active_jobs: 1000\n' > "$W/sscregd.yaml"
start() {  # name grpc-port-file dashboard-port
  "$B/server/sscregd" --config "$W/sscregd.yaml" --listen 127.0.0.1:0 --port-file "$W/$1.port" --data-dir "$W/data" --reference "$S/reference.las" \
    --store "$URL" --instance-id "$1" --threads 1 --dashboard-listen "127.0.0.1:$2" 2> "$W/$1.log" &
}
D1=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
D2=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
start d1 "$D1"; P1=$!
until grep -q "reference loaded" "$W/d1.log" 2>/dev/null; do sleep 0.2; done   # d1 writes the reference cache
start d2 "$D2"; P2=$!
until grep -q "reference loaded" "$W/d2.log" 2>/dev/null; do sleep 0.2; done
rss() { awk '/VmRSS/ {print $2}' "/proc/$1/status"; }
echo "RSS after the reference: d1 $(rss $P1) kB, d2 $(rss $P2) kB"
G1=127.0.0.1:$(cat "$W/d1.port"); G2=127.0.0.1:$(cat "$W/d2.port")
/usr/bin/python3 tests/bench/load.py --servers "$G1,$G2" --dashboards "127.0.0.1:$D1,127.0.0.1:$D2" --drive "$S/source.las" \
  --trajectory "$S/trajectory.csv" --submitters 2 --jobs 1 --pollers 5 > /dev/null
echo "RSS after a warm-up round: d1 $(rss $P1) kB, d2 $(rss $P2) kB"
for round in $(seq "$ROUNDS"); do
  /usr/bin/python3 tests/bench/load.py --servers "$G1,$G2" --dashboards "127.0.0.1:$D1,127.0.0.1:$D2" --drive "$S/source.las" \
    --trajectory "$S/trajectory.csv" --submitters "$SUB" --jobs "$JOBS" --pollers "$POLL"
  echo "RSS after load round $round: d1 $(rss $P1) kB, d2 $(rss $P2) kB"
done
echo "jobs run by d1: $(grep -c 'succeeded$' "$W/d1.log"), by d2: $(grep -c 'succeeded$' "$W/d2.log")"
