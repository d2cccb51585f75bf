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
volumes:
  aclab-data:
