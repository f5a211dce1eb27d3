# One sscregd with its SQLite queue and local blobs (docker compose -f deploy/compose.yaml up).
# The reference is mounted read-only from ./reference; jobs, results and the reference cache
# live in the sscreg-data volume. Several daemons on one PostgreSQL queue need the PostgreSQL
# job store (not built yet, see deploy/README.md).
services:
  sscregd:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: sscreg:latest
    ports:
      - "50051:50051"
      - "9464:9464"
      - "8080:8080"
    volumes:
      - sscreg-data:/var/lib/sscreg
      - ./reference:/var/lib/sscreg/reference:ro
      - ./compose-sscregd.yaml:/etc/sscreg/sscregd.yaml:ro
    stop_signal: SIGTERM
    stop_grace_period: 60s
    restart: unless-stopped
volumes:
  sscreg-data: {}
