# sscregd configuration: every key, with the default or an example value. Flags given on the
# command line win over this file; an unknown key is an error naming it.

# gRPC address. Port 0 picks a free port (tests). A non-loopback address needs tokens_file
# (or insecure: true, to accept anyone on the network).
listen: "0.0.0.0:50051"
# Jobs database (jobs.db, SQLite in WAL mode) and blobs (uploads, results).
data_dir: "/var/lib/sscreg"
# The job queue: "" for SQLite in data_dir, or PostgreSQL shared by several daemons (which
# then share data_dir too: NFS or a ReadWriteMany volume). A claimed job is leased for
# store_lease_s, renewed every third of it; a dead daemon's jobs are taken over after it.
# instance_id names this daemon in the queue ("" = host name and listen address).
store: ""
store_lease_s: 30
instance_id: ""
# The reference cloud(s) every job registers to, loaded at start.
references:
  - "/var/lib/sscreg/reference/city.laz"
# Registration settings every job starts from ("sscreg config" prints one; docs/CONFIG.md);
# a job's own options win over its flags. Unset: the defaults.
# registration_config: "/etc/sscreg/registration.yaml"
# The reference index cache ("" = DATA_DIR/reference.cache, "off" = none): a restart reads it
# instead of rebuilding the index while the files (path, size, time) are unchanged.
reference_cache: ""
# Tiled reference for references larger than memory: tiles of reference_tile_size_m metres
# held in at most reference_memory_budget bytes (0: the whole reference in one index). Each
# job gets the tiles within reference_tile_margin_m of its drive.
reference_memory_budget: 0
reference_tile_size_m: 200
reference_tile_margin_m: 60
# Jobs run at once, and compute threads they share (0: all cores).
workers: 1
threads: 0
# Bearer tokens: one '<tenant> <role> <sha256-hex>' per line; roles submitter, viewer, admin.
# `sscregd --hash-token TOKEN` prints the hash.
tokens_file: "/etc/sscreg/tokens"
# TLS: both or neither.
tls_cert: ""
tls_key: ""
# Prometheus /metrics ("" = off).
metrics_listen: "0.0.0.0:9464"
# The web dashboard and its JSON API (/api/jobs...; "" = off); it asks for a token like the
# gRPC API (open it as http://HOST:8080/#token=TOKEN, a viewer token sees every tenant).
dashboard_listen: "0.0.0.0:8080"
insecure: false
# gRPC message size limit, bytes.
max_message_bytes: 8388608
# SIGTERM: running jobs get this long to finish, then go back to the queue.
drain_timeout_s: 30
# Per tenant.
limits:
  max_upload_bytes: 17179869184
  max_points: 2000000000
  max_concurrent_uploads: 4
  max_active_jobs: 100
