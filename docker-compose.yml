services:
  aclab:
    build: .
    image: aclab:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      ACLAB_DATA_DIR: /data
      # Set the operator password on first start (stored hashed in the database).
      ACLAB_OPERATOR_PASSWORD: ${ACLAB_OPERATOR_PASSWORD:-change-me}
    volumes:
      - aclab-data:/data
    restart: unless-stopped
volumes:
  aclab-data:
