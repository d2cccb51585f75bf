# `docker compose up`: the lab on SQLite (database on the volume aclab-data); needs only
# ACLAB_OPERATOR_PASSWORD.  `docker compose --profile postgres up aclab-pg postgres`: the multi-station
# variant, which needs POSTGRES_PASSWORD too (docs/deployment.md).  tests/unit/test_deployment.py checks
# both with `docker-compose config` (Debian's Compose).
services:
  aclab:
    build: .
    image: aclab:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      ACLAB_DATA_DIR: /data
      # The operator password for the first start (stored hashed; at least 12 characters). There is no
      # default: `ACLAB_OPERATOR_PASSWORD=... docker compose up` (or an .env file), else compose refuses.
      ACLAB_OPERATOR_PASSWORD: ${ACLAB_OPERATOR_PASSWORD:?set ACLAB_OPERATOR_PASSWORD (at least 12 characters)}
    volumes:
      - aclab-data:/data
    restart: unless-stopped
  # The profile's services must not make POSTGRES_PASSWORD mandatory for the whole file: Compose
  # interpolates every service, active profile or not (a `:?` here stopped the plain `docker compose up`).
  # So it is read with `:-` and refused by the services themselves when empty: aclab-pg's command below,
  # and the postgres image, which does not initialise a database without a superuser password.
  aclab-pg:
    profiles: ["postgres"]
    build: .
    image: aclab:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      ACLAB_DATA_DIR: /data
      # no password in the URL (it would be printed wherever the URL is): libpq reads PGPASSWORD
      DATABASE_URL: postgresql+psycopg://aclab@postgres:5432/aclab
      PGPASSWORD: ${POSTGRES_PASSWORD:-}
      ACLAB_OPERATOR_PASSWORD: ${ACLAB_OPERATOR_PASSWORD:?set ACLAB_OPERATOR_PASSWORD (at least 12 characters)}
    command:
      - sh
      - -c
      - >-
        test -n "$$PGPASSWORD" || { echo "aclab-pg: set POSTGRES_PASSWORD (the postgres profile needs it)" >&2; exit 2; };
        aclab init-db && exec aclab serve --host 0.0.0.0 --port 8000
    volumes:
      - aclab-data:/data
    depends_on:
      postgres:
        condition: service_healthy
    restart: unless-stopped
  postgres:
    profiles: ["postgres"]
    image: postgres:15
    environment:
      POSTGRES_USER: aclab
      POSTGRES_DB: aclab
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-}
    volumes:
      - aclab-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U aclab -d aclab"]
      interval: 2s
      retries: 30
    restart: unless-stopped
volumes:
  aclab-data:
  aclab-pg:
