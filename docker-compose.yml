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
  # The multi-station variant: `docker compose --profile postgres up aclab-pg postgres` (README).
  aclab-pg:
    profiles: ["postgres"]
    build: .
    image: aclab:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      ACLAB_DATA_DIR: /data
      DATABASE_URL: postgresql+psycopg://aclab:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/aclab
      ACLAB_OPERATOR_PASSWORD: ${ACLAB_OPERATOR_PASSWORD:?set ACLAB_OPERATOR_PASSWORD}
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
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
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
