# PostgreSQL and two sscregd sharing its job queue and one data volume (blobs, results,
# reference caches): docker compose -f deploy/compose.yaml up. The reference is mounted
# read-only from ./reference. Either daemon takes uploads and serves every job; a job whose
# daemon dies is taken over by the other after its lease (store_lease_s).
services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: sscreg
      POSTGRES_PASSWORD: sscreg
      POSTGRES_DB: sscreg
    volumes:
      - pg-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "sscreg"]
      interval: 5s
      retries: 20
    restart: unless-stopped
  sscregd-1:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: sscreg:latest
    command: ["--instance-id", "sscregd-1"]
    depends_on:
      postgres: {condition: service_healthy}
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
  sscregd-2:
    image: sscreg:latest
    command: ["--instance-id", "sscregd-2"]
    depends_on:
      postgres: {condition: service_healthy}
      sscregd-1: {condition: service_started}  # builds the image first
    ports:
      - "50052:50051"
      - "9465:9464"
      - "8081:8080"
    volumes:
      - sscreg-data:/var/lib/sscreg
      - ./reference:/var/lib/sscreg/reference:ro
      - ./compose-sscregd.yaml:/etc/sscreg/sscregd.yaml:ro
    stop_signal: SIGTERM
    stop_grace_period: 60s
    restart: unless-stopped
volumes:
  pg-data: {}
  sscreg-data: {}
