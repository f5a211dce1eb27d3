# sscregd in compose (deploy/compose.yaml): loopback-free listening without tokens, for a
# private network only; put tokens_file (and TLS) here before exposing the port.
listen: "0.0.0.0:50051"
data_dir: "/var/lib/sscreg"
store: "postgresql://sscreg:sscreg@postgres:5432/sscreg"
references:
  - "/var/lib/sscreg/reference/reference.las"
workers: 1
metrics_listen: "0.0.0.0:9464"
dashboard_listen: "0.0.0.0:8080"
insecure: true
