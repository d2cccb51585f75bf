# aclab service image: the same `aclab serve` as `make run`, database on a volume (/data).
FROM python:3.11-slim-bookworm
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 \
    ACLAB_DATA_DIR=/data ACLAB_HOST=0.0.0.0 ACLAB_PORT=8000 \
    PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu
WORKDIR /app
COPY pyproject.toml README.md constraints.txt ./
COPY backend ./backend
COPY device ./device
COPY models ./models
COPY frontend ./frontend
# the versions of the lock (constraints.txt, `make lock`), as `make setup` installs them
RUN pip install --no-cache-dir -c constraints.txt -e . && useradd -m aclab && mkdir -p /data && chown aclab /data
USER aclab
VOLUME ["/data"]
EXPOSE 8000
CMD ["sh", "-c", "aclab init-db && aclab serve --host 0.0.0.0 --port 8000"]
