apiVersion: v1
kind: ConfigMap
metadata:
  name: sscregd-config
  labels: {app: sscregd}
data:
  sscregd.yaml: |
    listen: "0.0.0.0:50051"
    data_dir: "/var/lib/sscreg"
    # The shared queue (the password comes from PGPASSWORD, set from the Secret).
    store: "postgresql://sscreg@postgres:5432/sscreg"
    store_lease_s: 30
    references:
      - "/var/lib/sscreg/reference/city.laz"
    reference_cache: ""
    # A city reference larger than the pod's memory: tiles within this budget (bytes).
    reference_memory_budget: 4294967296
    reference_tile_size_m: 200
    reference_tile_margin_m: 60
    workers: 1
    threads: 0
    tokens_file: "/etc/sscreg/secret/tokens"
    tls_cert: "/etc/sscreg/secret/tls.crt"
    tls_key: "/etc/sscreg/secret/tls.key"
    metrics_listen: "0.0.0.0:9464"
    dashboard_listen: "0.0.0.0:8080"
    drain_timeout_s: 30
    limits:
      max_upload_bytes: 17179869184
      max_concurrent_uploads: 4
      max_active_jobs: 100
